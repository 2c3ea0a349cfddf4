# make demo: the balance recipe of balance_shared.yaml on a budget of a few minutes
# (2 cores): it beats eq. 29 on held-out seeds (docs/learning.md has the learning curves).
train:
  task: balance
  mode: shared
  algo: ppo
  env:
    action_mode: offset               # a = target deviation of the cable from rest (±max_offset)
  total_timesteps: 400000             # drone steps: 50k env steps
  n_envs: 4
  vec_env: batched                    # one process; same trajectories as dummy / subproc
  seed: 0
  normalize_obs: false                # the observations are O(1) by design
  normalize_reward: true
  checkpoint_every: 100000
  eval_every: 10000000                # none during the demo: make demo evaluates after
  eval_episodes: 0
  ppo:
    learning_rate: 3.0e-4
    n_steps: 128                      # per drone slot: 4 envs x 8 drones x 128 = 4096 per update
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.6}

# The shipped balance policy: PPO with one policy shared by the 8 drones (PettingZoo API,
# parameter sharing), team reward, offset action interface (docs/learning.md says why).
# Reproduce: rcdpr-train --config balance_shared --run-dir runs/balance_shared
train:
  task: balance
  mode: shared
  algo: ppo
  env:
    action_mode: offset               # a = target deviation of the cable from rest (±max_offset)
  total_timesteps: 1600000            # drone steps (8 per env step): 200k env steps
  n_envs: 4
  vec_env: batched                    # one process; same trajectories as dummy / subproc
  seed: 0
  normalize_obs: false                # the observations are O(1) by design
  normalize_reward: true
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, tension-feedback]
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

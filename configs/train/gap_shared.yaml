# The shipped gap policy: PPO with one policy shared by the 8 drones (PettingZoo API,
# parameter sharing), team reward, offset action interface (docs/learning.md says why).
# Reproduce: rcdpr-train --config gap_shared --run-dir runs/gap_shared
train:
  task: gap
  mode: shared
  algo: ppo
  env:
    action_mode: offset               # a = target deviation of the cable from rest (±max_offset)
    max_offset: 0.8                   # rad: the gap task needs shrinks of up to 0.6 rad
  total_timesteps: 2000000            # drone steps (8 per env step)
  n_envs: 4
  vec_env: batched                    # one process; same trajectories as dummy / subproc
  seed: 0
  normalize_obs: false                # the observations are O(1) by design
  normalize_reward: true
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, shrink-bloom]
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

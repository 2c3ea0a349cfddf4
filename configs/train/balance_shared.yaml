# PPO, one policy shared by every drone (PettingZoo API, parameter sharing), balance task.
train:
  task: balance
  mode: shared
  env:
    max_rate: 0.3                      # rad/s; slower cable rates are easier to explore
    system_overrides: ["backend=numba"]  # compiled control tick (same physics to 1e-6)
  total_timesteps: 1200000            # drone steps (8 per env step): 150k env steps
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: true
  normalize_reward: true
  checkpoint_every: 100000
  eval_every: 400000
  eval_episodes: 2
  eval_seed: 10000
  eval_baselines: [fixed-frame]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 256          # per drone slot: 2 envs x 8 drones x 256 = 4096 per update
    batch_size: 512
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}

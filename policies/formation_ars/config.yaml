train:
  task: formation
  mode: shared
  algo: ars
  env:
    action_mode: polar_rate
  total_timesteps: 24576000
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000
  eval_every: 1024000
  eval_episodes: 5
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - shrink-bloom
  - radius-feedback
  device: cpu
  torch_threads: 1
  ppo: {}
  sac: {}
  ars:
    directions: 8
    top_directions: 4
    noise: 0.003
    step_size: 0.001
    seeds_per_direction: 4
  pretrain: {}
  init_from: null
  lr_schedule: constant
  residual: radius-feedback
  engine: sb3
  rllib: {}

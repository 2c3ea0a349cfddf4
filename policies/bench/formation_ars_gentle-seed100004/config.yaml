train:
  task: formation
  mode: shared
  algo: ars
  env:
    action_mode: polar_rate
  total_timesteps: 8192000
  n_envs: 2
  vec_env: subproc
  seed: 100004
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000
  eval_every: 1024000
  eval_episodes: 10
  eval_seed: 10000
  eval_baselines: []
  best_payload_err_ratio: null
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
    reward_weights:
      formation: 3.0
      tracking: 5.0
  pretrain: {}
  init_from: policies/formation_ars_radius
  lr_schedule: constant
  curriculum: {}
  residual: radius-feedback
  engine: sb3
  rllib: {}

train:
  task: gap
  mode: shared
  algo: mappo
  env:
    action_mode: offset
    max_offset: 0.8
  total_timesteps: 3200000
  n_envs: 4
  vec_env: batched
  seed: 100000
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - shrink-bloom
  device: cpu
  torch_threads: 1
  ppo:
    learning_rate: 0.0003
    n_steps: 128
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch:
      - 64
      - 64
      log_std_init: -1.6
  sac: {}
  ars: {}
  pretrain: {}
  init_from: null
  lr_schedule: constant
  curriculum:
    setting: half_width
    start:
    - 1.05
    - 1.2
    steps: 1000000
  residual: null
  engine: sb3
  rllib: {}

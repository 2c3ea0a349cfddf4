train:
  task: balance
  mode: shared
  algo: sac
  env:
    action_mode: offset
  total_timesteps: 1600000
  n_envs: 4
  vec_env: batched
  seed: 100016
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - tension-feedback
  best_payload_err_ratio: null
  device: cpu
  torch_threads: 1
  ppo: {}
  sac:
    learning_rate: 0.0003
    buffer_size: 400000
    learning_starts: 8000
    batch_size: 512
    gamma: 0.99
    train_freq: 8
    gradient_steps: 8
    policy_kwargs:
      net_arch:
      - 64
      - 64
  ars: {}
  pretrain: {}
  init_from: null
  lr_schedule: constant
  curriculum: {}
  residual: null
  engine: sb3
  rllib: {}

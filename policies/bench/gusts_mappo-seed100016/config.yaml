train:
  task: gusts
  mode: shared
  algo: mappo
  env:
    action_mode: offset
  total_timesteps: 2400000
  n_envs: 4
  vec_env: batched
  seed: 100016
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 400000
  eval_episodes: 16
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - tension-feedback
  best_payload_err_ratio: null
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
  init_from: policies/balance_mappo
  lr_schedule: constant
  curriculum: {}
  residual: null
  engine: sb3
  rllib: {}

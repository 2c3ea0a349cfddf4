train:
  task: balance
  mode: shared
  env:
    max_rate: 0.3
    system_overrides:
    - backend=numba
  total_timesteps: 1200000
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: true
  normalize_reward: true
  checkpoint_every: 100000
  eval_every: 400000
  eval_episodes: 2
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  device: cpu
  ppo:
    learning_rate: 0.0003
    n_steps: 256
    batch_size: 512
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch:
      - 64
      - 64
      log_std_init: -1.5
  pretrain: {}

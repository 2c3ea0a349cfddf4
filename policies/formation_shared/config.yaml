train:
  task: formation
  mode: shared
  algo: ppo
  env:
    action_mode: offset
    max_offset: 0.8
  total_timesteps: 1200000
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 100000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - shrink-bloom
  device: cpu
  torch_threads: 1
  ppo:
    learning_rate: 0.0001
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
  sac: {}
  pretrain:
    baseline: shrink-bloom
    baseline_options:
      radius_gain: 2.0
    episodes: 32
    epochs: 40
    log_std: -2.3
    seed: 20000
    critic_rollouts: 5

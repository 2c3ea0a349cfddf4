# SAC, one policy shared by the 8 drones (off-policy), balance task, offset action interface.
train:
  task: balance
  mode: shared
  algo: sac
  env:
    action_mode: offset
  total_timesteps: 1600000            # drone steps (8 per env step)
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: false             # SAC learns from the raw reward (replay buffer)
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines: [fixed-frame, tension-feedback]
  sac:
    learning_rate: 3.0e-4
    buffer_size: 400000
    learning_starts: 8000
    batch_size: 512
    gamma: 0.99
    train_freq: 8                     # env steps of the 32 drone slots between updates
    gradient_steps: 8
    policy_kwargs: {net_arch: [64, 64]}

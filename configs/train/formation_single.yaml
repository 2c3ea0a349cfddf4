# PPO, one policy for the whole team (Gymnasium API), formation task, 2 CPU cores.
train:
  task: formation
  mode: single
  env:
    action_mode: offset
    max_offset: 0.8
  total_timesteps: 200000
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 10000
  eval_every: 20000
  eval_episodes: 2
  eval_seed: 10000
  eval_baselines: [fixed-frame]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 512          # per env: 1024 steps per update
    batch_size: 256
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [128, 128]}

# PPO, one policy shared by every drone (PettingZoo API, parameter sharing), formation task.
train:
  task: formation
  mode: shared
  env: {}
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
    n_steps: 256          # per drone slot: 2 envs x 8 drones x 256 = 4096 per update
    batch_size: 512
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64]}

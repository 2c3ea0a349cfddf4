# make demo: a short shared-policy PPO run on the balance task (a few minutes on 2 cores).
train:
  task: balance
  mode: shared
  env: {}
  total_timesteps: 16384
  n_envs: 2
  vec_env: subproc
  seed: 0
  checkpoint_every: 8192
  eval_every: 1000000      # no evaluation during the demo run; make demo evaluates after
  eval_episodes: 0
  ppo:
    n_steps: 128
    batch_size: 512
    n_epochs: 5
    gamma: 0.98
    policy_kwargs: {net_arch: [64, 64]}

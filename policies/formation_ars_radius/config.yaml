# The ARS policy of policies/formation_ars plus more radius feedback on its polar channel:
# W is formation_ars's with W[1, 23] lowered by 1.0, so the radius-feedback law's gain,
# 2 rad/s per m of radius error, becomes 2.5 (the law reads o_i[23] = r - r*, and acts at
# 1 / max_rate = 2 per rad/s). Made by hand, not trained: of the changes {0, 0.5, 0.75, 1,
# 1.25, 1.5, 2, 3} on the tuning seeds 10000-10009 the reward rises to 1.25-1.5 (+2.4) and
# 2 ends an episode; 1.0 is within 0.1 of the best reward at half the change that ends
# one (docs/learning.md). The start of configs/train/formation_ars_gentle.yaml's search.
train:
  task: formation
  mode: shared
  algo: ars
  env:
    action_mode: polar_rate
  total_timesteps: 24576000
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000
  eval_every: 1024000
  eval_episodes: 5
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - shrink-bloom
  - radius-feedback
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
  pretrain: {}
  init_from: null
  lr_schedule: constant
  residual: radius-feedback
  engine: sb3
  rllib: {}

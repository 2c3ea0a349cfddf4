# formation, augmented random search (ARS, train/engines/ars.py) of a linear correction W o_i added
# to the decentralised radius-feedback law, W shared by the 8 drones, in the polar-rate
# interface (the azimuth channel is a bounded offset, so a bias does not integrate). Each
# iteration scores 8 directions both ways on 4 whole deterministic episodes and steps along
# the best 4: 64 episodes, 204,800 drone steps. The search that lifted the law's reward at
# its formation error in docs/learning.md; 2 worker processes.
# policies/formation_ars is this run (seed 0, 54 minutes on 2 cores; docs/policies.md, docs/learning.md).
# Run: rcdpr-train --config formation_ars --run-dir runs/formation_ars
train:
  task: formation
  mode: shared
  algo: ars
  residual: radius-feedback
  env:
    action_mode: polar_rate
  total_timesteps: 24576000           # drone steps: about 128 iterations
  n_envs: 2                           # worker processes
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false             # ARS scales its step by the spread of the returns
  checkpoint_every: 1024000           # every 5 iterations
  eval_every: 1024000
  eval_episodes: 5
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, shrink-bloom, radius-feedback]
  ars:
    directions: 8
    top_directions: 4
    noise: 0.003
    step_size: 0.001
    seeds_per_direction: 4

# formation, the ARS search of formation_ars.yaml continued from policies/formation_ars with
# a richer linear policy: the features add a constant and the first 4 harmonics of each
# drone's attachment azimuth (ars.harmonics, rcdpr_agents.linear), so the shared weights can
# give each drone its own constant command, a fixed stagger of the team like the one MAPPO
# learned, which a function linear in the observation cannot. The new weights start at 0,
# so the search starts at the shipped policy. Scored as formation_ars; 10 tuning episodes.
# A negative result kept to reproduce it: 38 iterations gained nothing (docs/learning.md).
# Run: rcdpr-train --config formation_ars_stagger --run-dir runs/formation_ars_stagger
train:
  task: formation
  mode: shared
  algo: ars
  residual: radius-feedback
  init_from: policies/formation_ars
  env:
    action_mode: polar_rate
  total_timesteps: 12288000           # drone steps: about 64 iterations
  n_envs: 2                           # worker processes
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000           # every 5 iterations
  eval_every: 1024000
  eval_episodes: 10
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [radius-feedback]
  ars:
    directions: 8
    top_directions: 4
    noise: 0.003
    step_size: 0.001
    seeds_per_direction: 4
    harmonics: 4

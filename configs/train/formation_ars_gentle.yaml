# formation, augmented random search (train/engines/ars.py) of a linear correction W o_i on the
# radius-feedback law (polar-rate interface), from policies/formation_ars_radius
# (policies/formation_ars's W with more radius feedback, by hand), with a search objective
# that prices what the task's reward barely sees: ars.reward_weights scores the
# directions with the formation term at 3x the task's weight and the payload tracking term
# at 100x (a millimetre of payload position error then costs as much as 3.3 mm of radius
# error, against 0.1 mm in the task's reward), so that the search keeps the start's
# formation error and payload error while it looks for reward (docs/learning.md). The
# policy's env, its evaluations and the eval/ curves keep the task's reward. 8 directions
# both ways on 4 whole episodes per iteration, 2 worker processes.
# Run: rcdpr-train --config formation_ars_gentle --run-dir runs/formation_ars_gentle
train:
  task: formation
  mode: shared
  algo: ars
  residual: radius-feedback
  init_from: policies/formation_ars_radius
  env:
    action_mode: polar_rate
  total_timesteps: 8192000            # drone steps: 40 iterations
  n_envs: 2                           # worker processes
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000           # every 5 iterations
  eval_every: 1024000
  eval_episodes: 10
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: []
  ars:
    directions: 8
    top_directions: 4
    noise: 0.003
    step_size: 0.001
    seeds_per_direction: 4
    reward_weights:
      formation: 3.0
      tracking: 5.0

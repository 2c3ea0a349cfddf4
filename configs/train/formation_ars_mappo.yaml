# formation, augmented random search (train/engines/ars.py) of a linear correction W o_i added to
# MAPPO's actor (policies/formation_mappo, residual: a trained run folder), W shared by
# the drones, in MAPPO's offset interface. The search starts at
# policies/formation_mappo_radius: W's only nonzero weight is the radius feedback
# -2.0 (r - r*) on the polar channel, which cuts MAPPO's formation error by an eighth and
# adds 16 to its reward on the tuning seeds. Each iteration scores 8 directions both ways
# on 4 whole deterministic episodes (64 episodes) and steps along the best 4.
# Run: rcdpr-train --config formation_ars_mappo --run-dir runs/formation_ars_mappo
train:
  task: formation
  mode: shared
  algo: ars
  residual: policies/formation_mappo
  init_from: policies/formation_mappo_radius
  env:
    action_mode: offset
    max_offset: 0.8
  total_timesteps: 12288000           # drone steps: about 60 iterations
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

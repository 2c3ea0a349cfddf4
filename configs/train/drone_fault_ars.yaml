# drone_fault with augmented random search (linear policy, shared by the drones) learning a
# residual on the fault-bloom law (rcdpr_agents.feedback.FaultBloom): each drone's offset
# target is the law's (bloom by 0.2 rad per unit of the broadcast fault severity) plus a
# linear correction of its own observation, which starts at zero.
# Run: rcdpr-train --config drone_fault_ars --run-dir runs/drone_fault_ars
# Not shipped: it does not beat the law (docs/learning.md, robust transport).
train:
  task: drone_fault
  mode: shared
  algo: ars
  residual: fault-bloom
  env:
    action_mode: offset
  total_timesteps: 4096000            # drone steps: 20 iterations
  n_envs: 2                           # worker processes
  vec_env: subproc
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 1024000           # every 5 iterations
  eval_every: 1024000
  eval_episodes: 10
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 6000 on
  eval_baselines: [fault-bloom]
  ars:
    directions: 8
    top_directions: 4
    noise: 0.005
    step_size: 0.002
    seeds_per_direction: 4

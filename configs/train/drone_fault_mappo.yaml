# drone_fault with MAPPO-style PPO, warm-started from the shipped balance_mappo policy (the
# same observations and action interface): it flies balance's trajectories already and
# must learn to re-shape the team when a drone weakens (its own bounds, and the health
# monitor's broadcast of the fault's severity in the goal's third entry, tell it).
# Run: rcdpr-train --config drone_fault_mappo --run-dir runs/drone_fault_mappo
# Not shipped: it does not learn to use the broadcast (docs/learning.md, robust transport).
train:
  task: drone_fault
  mode: shared
  algo: mappo
  env:
    action_mode: offset
  init_from: policies/balance_mappo
  total_timesteps: 2400000            # drone steps (8 per env step): 300k env steps
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 400000
  eval_episodes: 4
  eval_seed: 10000                    # tuning seeds; evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, tension-feedback]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 128
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.6}

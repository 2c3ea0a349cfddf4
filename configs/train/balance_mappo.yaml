# balance_shared with MAPPO-style PPO (agents/mappo.py): the shared actor reads each drone's
# own observation, a centralised critic the global state (all 8 observations) too; the
# settings are balance_shared's, untuned (mappo reads the ppo: section).
# Run: rcdpr-train --config balance_mappo --run-dir runs/balance_mappo
train:
  task: balance
  mode: shared
  algo: mappo                         # PPO with a centralised critic (shared mode only)
  env:
    action_mode: offset               # a = target deviation of the cable from rest (±max_offset)
  total_timesteps: 1600000            # drone steps (8 per env step): 200k env steps
  n_envs: 4
  vec_env: batched                    # one process; same trajectories as dummy / subproc
  seed: 0
  normalize_obs: false                # the observations are O(1) by design
  normalize_reward: true
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, tension-feedback]
  ppo:                                # mappo's settings
    learning_rate: 3.0e-4
    n_steps: 128                      # per drone slot: 4 envs x 8 drones x 128 = 4096 per update
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.6}

# gusts with MAPPO-style PPO, warm-started from the shipped balance_mappo policy (the same
# observations and action interface): it balances the tensions on balance's trajectories
# already, and keeps more gusts episodes whole than eq. (29) before any training here; it
# must learn to ride out a wind it cannot see, from its tensions and the payload's motion.
# (From scratch the same recipe was no better than eq. (29): docs/learning.md, robust
# transport.) The shipped policy is the run's best/ on 16 tuning episodes (with 4, every
# checkpoint kept them whole and they did not tell checkpoints apart: docs/learning.md).
# Run: rcdpr-train --config gusts_mappo --run-dir runs/gusts_mappo
train:
  task: gusts
  mode: shared
  algo: mappo
  env:
    action_mode: offset
  init_from: policies/balance_mappo
  total_timesteps: 2400000            # drone steps (8 per env step): 300k env steps
  n_envs: 4
  vec_env: batched
  seed: 100000                       # the benchmark's first training seed
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 400000
  eval_episodes: 16                   # best/ is chosen on these: 4 did not tell checkpoints apart
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 6000 on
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

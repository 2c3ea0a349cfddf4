# unknown_load with MAPPO-style PPO from scratch: the team must learn to shape itself for
# a payload whose mass and centre of mass it cannot see, from its tensions and the
# payload's motion. (Warm-started from balance_mappo, which keeps fewer episodes whole on
# this task than eq. (29), it did worse: docs/learning.md, robust transport.)
# The shipped policy is the run's best/ on 16 tuning episodes (policies/unknown_load_mappo):
# the highest reward among the evaluations whose payload error is within 1.5x eq. (29)'s.
# Run: rcdpr-train --config unknown_load_mappo --run-dir runs/unknown_load_mappo
train:
  task: unknown_load
  mode: shared
  algo: mappo
  env:
    action_mode: offset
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
  best_payload_err_ratio: 1.5         # best/ tracks within 1.5x eq. (29) (fixed-frame) on them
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

# gusts with MAPPO-style PPO from scratch: the team must learn to re-shape itself under a
# wind it cannot see, from its tensions and the payload's motion (the greedy optimiser,
# which follows the wind with the controller's full state, keeps most episodes whole).
# Run: rcdpr-train --config gusts_mappo --run-dir runs/gusts_mappo
# Not shipped: no better than eq. (29) on study seeds (docs/learning.md, robust transport).
train:
  task: gusts
  mode: shared
  algo: mappo
  env:
    action_mode: offset
  total_timesteps: 2400000            # drone steps (8 per env step): 300k env steps
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 400000
  eval_episodes: 4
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

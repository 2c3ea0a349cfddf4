# formation, a residual policy: PPO with a centralised critic (MAPPO-style), shared by the
# 8 drones, learns a correction added to the decentralised radius-feedback law (each
# drone's action = law + network, agents/residual.py), from the law's behaviour at step 0.
# Run: rcdpr-train --config formation_residual --run-dir runs/formation_residual
train:
  task: formation
  mode: shared
  algo: mappo
  residual: radius-feedback
  env: {}                             # the rate interface the law acts in
  total_timesteps: 1200000            # drone steps (8 per env step): 150k env steps
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 100000
  eval_episodes: 3
  eval_seed: 10000                    # tuning seeds; the evaluation seeds are 1000 on
  eval_baselines: [fixed-frame, shrink-bloom, radius-feedback]
  lr_schedule: linear
  ppo:
    learning_rate: 1.0e-4
    n_steps: 256
    batch_size: 2048
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -2.3}

# formation, PPO shared by the 8 drones in the polar-rate interface, warm-started by cloning
# the decentralised radius-feedback law (its rate actions relabelled exactly into that
# interface, then DAgger), then PPO on the task's own reward, with the settings that held the
# clone longest (critic alone for 20 rollouts, action std 0.05, clip 0.1). No policy is
# shipped from it: the clone flies at the law's level and PPO has only taken it down
# (docs/learning.md, where the other variants are the overrides of this file).
# Run: rcdpr-train --config formation_radius --run-dir runs/formation_radius
train:
  task: formation
  mode: shared
  algo: ppo
  env:
    action_mode: polar_rate
    max_offset: 0.8
  total_timesteps: 1200000            # drone steps (8 per env step): 150k env steps
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
  eval_every: 100000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines: [fixed-frame, shrink-bloom, radius-feedback]
  lr_schedule: linear
  pretrain:
    baseline: radius-feedback
    episodes: 32                      # seeds 20000..20031, disjoint from training and eval
    epochs: 40
    dagger_rounds: 2
    log_std: -3.0                     # action std 0.05
    seed: 20000
    critic_rollouts: 20               # the critic learns alone for 20 rollouts first
  ppo:
    learning_rate: 1.0e-4
    n_steps: 512
    batch_size: 4096
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.1
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64]}

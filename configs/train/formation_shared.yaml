# policies/formation_shared: PPO shared by the 8 drones, team reward, offset action
# interface, warm-started by cloning the closed-loop shrink/bloom baseline (its rates
# relabelled as offsets and replayed in the offset interface), then improved by PPO on the
# task reward. It does not beat shrink/bloom's formation error (docs/policies.md). The shipped run
# cloned the law as it was before 2026-12-22, when its closed loop read the radius target
# 0.325 s ahead; a new run clones the present-target law, so it will differ.
# Reproduce: rcdpr-train --config formation_shared --run-dir runs/formation_shared
train:
  task: formation
  mode: shared
  algo: ppo
  env:
    action_mode: offset
    max_offset: 0.8                   # rad: radii down to 0.65 m need 0.55 rad of shrink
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
  eval_baselines: [fixed-frame, shrink-bloom]
  pretrain:
    baseline: shrink-bloom
    baseline_options: {radius_gain: 2.0}  # the gain the shipped run cloned (now 4 by default)
    episodes: 32                      # seeds 20000..20031, disjoint from training and eval
    epochs: 40
    log_std: -2.3
    seed: 20000
    critic_rollouts: 5                # the critic learns alone for 5 rollouts first
  ppo:
    learning_rate: 1.0e-4
    n_steps: 128
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64]}

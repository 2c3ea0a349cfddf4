# The shipped balance policy: one policy shared by every drone (PettingZoo API), warm-started
# by behaviour cloning of the greedy optimiser, then improved by PPO on the task reward.
# Reproduce: rcdpr-train --config balance_shared_bc --run-dir runs/balance_shared_bc
train:
  task: balance
  mode: shared
  env:
    max_rate: 0.3                      # rad/s; slower cable rates are easier to explore
    system_overrides: ["backend=numba"]  # compiled control tick (same physics to 1e-6)
  total_timesteps: 800000              # drone steps (8 per env step): 100k env steps
  n_envs: 2
  vec_env: subproc
  seed: 0
  normalize_obs: true
  normalize_reward: true
  checkpoint_every: 100000
  eval_every: 200000
  eval_episodes: 2
  eval_seed: 10000
  eval_baselines: [fixed-frame, greedy]
  pretrain:
    baseline: greedy
    episodes: 12                       # seeds 20000..20011, disjoint from training/eval
    epochs: 40
    log_std: -2.0
    seed: 20000
  ppo:
    learning_rate: 1.0e-4
    n_steps: 256                       # per drone slot: 2 envs x 8 x 256 = 4096 per update
    batch_size: 1024
    n_epochs: 5
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.1
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64]}

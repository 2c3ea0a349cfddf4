# The shipped gap policy (policies/gap_mappo): MAPPO-style PPO, the shared actor reading each
# drone's own observation, a centralised critic the global state; offset action interface,
# team reward. The training windows narrow from wide to the task's over the first 1 M drone
# steps (the curriculum below): without it one of five benchmark seeds never found the
# shrink that passes the window within 3.2 M, with it every seed does (at 1.0 M to 2.8 M).
# A seed can lose the pass again, so the shipped policy is the run's best/
# (docs/benchmark.md, docs/learning.md). The seed is the benchmark's first.
# Reproduce: rcdpr-train --config gap_mappo --run-dir runs/gap_mappo
train:
  task: gap
  mode: shared
  algo: mappo
  env:
    action_mode: offset
    max_offset: 0.8
  curriculum:                       # training windows from wide to the task's
    setting: half_width
    start: [1.05, 1.2]                # m: the resting team passes the widest
    steps: 1000000                    # then the task's [0.8, 0.95] to the end
  total_timesteps: 3200000
  n_envs: 4
  vec_env: batched
  seed: 100000
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 200000
  eval_every: 200000
  eval_episodes: 3
  eval_seed: 10000
  eval_baselines:
  - fixed-frame
  - shrink-bloom
  device: cpu
  torch_threads: 1
  ppo:
    learning_rate: 0.0003
    n_steps: 128
    batch_size: 1024
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch:
      - 64
      - 64
      log_std_init: -1.6
  sac: {}
  pretrain: {}

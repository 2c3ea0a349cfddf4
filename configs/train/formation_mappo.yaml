# policies/formation_mappo (the base of policies/formation_ars_mappo): MAPPO-style PPO
# (centralised critic), offset action interface, team reward, from scratch. A higher
# episode reward than every baseline on the evaluation seeds, a formation error above the
# radius-feedback law's, and 1.8x shrink/bloom's payload error (docs/policies.md).
# Reproduce: rcdpr-train --config formation_mappo --run-dir runs/formation_mappo
# (the shipped run went to 1.6 M drone steps, then on to 2.4 M with --resume).
train:
  task: formation
  mode: shared
  algo: mappo
  env:
    action_mode: offset
    max_offset: 0.8
  total_timesteps: 2400000
  n_envs: 4
  vec_env: batched
  seed: 0
  normalize_obs: false
  normalize_reward: true
  checkpoint_every: 400000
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

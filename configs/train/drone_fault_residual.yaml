# drone_fault with MAPPO-style PPO learning a residual on the fault-bloom law
# (rcdpr_agents.feedback.FaultBloom): each drone's action is the law's offset target
# (bloom by 0.2 rad per unit of the broadcast fault severity) plus a learned correction,
# which starts at exactly zero (rcdpr_agents.residual). Decentralised at deployment: the
# law and the policy read the drone's own observation.
# Run: rcdpr-train --config drone_fault_residual --run-dir runs/drone_fault_residual
# Not shipped: it does not beat the law (docs/learning.md, robust transport).
train:
  task: drone_fault
  mode: shared
  algo: mappo
  residual: fault-bloom
  env:
    action_mode: offset               # the law's interface: a = target deviation from rest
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
  eval_baselines: [fixed-frame, fault-bloom]
  lr_schedule: linear
  ppo:                                # at 3e-4, 128, 1024 and log-std -1.6 it did worse
    learning_rate: 1.0e-4
    n_steps: 256
    batch_size: 2048
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: {net_arch: [64, 64], log_std_init: -2.3}

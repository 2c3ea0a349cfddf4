# balance_mappo on RLlib (engine: rllib, rcdpr_train.engines.rllib): multi-agent PPO with a
# centralised critic on the global state and one policy shared by the drones, the same PPO
# settings; 4 envs on 2 Ray env runners. Rewards are not normalised (RLlib has no running
# return normalisation), and there is no evaluation during training: evaluate the run with
# rcdpr-eval (in .venv-rllib). Run: .venv-rllib/bin/rcdpr-train --config balance_rllib
# (--address HOST:6379 to train on a running Ray cluster). Not tuned on RLlib.
train:
  task: balance
  mode: shared
  algo: mappo
  env:
    action_mode: offset
  total_timesteps: 1600000
  n_envs: 4
  seed: 0
  normalize_obs: false
  normalize_reward: false
  checkpoint_every: 200000
  eval_episodes: 0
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
  engine: rllib
  rllib:
    num_env_runners: 2
    num_learners: 0
    policies: shared

"""Training engines: stable-baselines3 (:mod:`.ppo`: PPO, MAPPO, SAC; its vector envs
:mod:`.vec`, callbacks :mod:`.callbacks` and cloning warm start :mod:`.pretrain`),
augmented random search (:mod:`.ars`) and RLlib (:mod:`.rllib`, which needs Ray), all
stopped by the same requests (:mod:`.interrupt`)."""

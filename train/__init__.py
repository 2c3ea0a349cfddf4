"""Training, evaluation and the paper's apps on top of the environments (``rcdpr_train``).

Three parts, and what they share at this level:

- :mod:`rcdpr_train.engines`: who trains: stable-baselines3 (PPO, MAPPO, SAC), augmented
  random search, RLlib, with their vector envs, callbacks, warm start and stop requests;
- :mod:`rcdpr_train.report`: what a policy or a run did: seeded evaluation and its
  tables, learning curves, plots;
- :mod:`rcdpr_train.apps`: programs built on both: the paper's scenarios
  (``rcdpr-reproduce``), ``make demo``, teleoperation (``rcdpr-teleop``);
- shared: :mod:`~rcdpr_train.config` (a training run's settings, read by the CLI, every
  engine, the evaluation during training and the demo), :mod:`~rcdpr_train.checkpoints`
  (atomic files and run folders: every part writes through it, the engines their
  checkpoints, the report its tables and ``best/``, the apps their recordings) and
  :mod:`~rcdpr_train.cli` (the console scripts ``rcdpr-train``, ``rcdpr-eval``,
  ``rcdpr-reproduce``, which hand their work to the parts).
"""

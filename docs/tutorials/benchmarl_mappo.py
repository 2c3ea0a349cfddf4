"""Use the env from BenchMARL: its MAPPO on a cable-transport task.

:class:`rcdpr_env.integrations.benchmarl.CableTransportTask` is a BenchMARL task enum, one
member per registered task; ``get_task(config={...})`` takes the env's keywords, and the
env hands BenchMARL the global state for its centralised critics. BenchMARL pins an
older TorchRL than the main venv and needs torchvision, so it runs in its own venv::

    make install-benchmarl
    .venv-benchmarl/bin/python docs/tutorials/benchmarl_mappo.py --frames 6000
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from benchmarl.algorithms import MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig

from rcdpr_env.integrations.benchmarl import CableTransportTask


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", type=int, default=4)
    parser.add_argument("--frames", type=int, default=6000, help="env steps in all")
    parser.add_argument("--frames-per-batch", type=int, default=2000)
    parser.add_argument("--episode-steps", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("runs/tutorial_benchmarl"))
    args = parser.parse_args(argv)

    task = CableTransportTask.BALANCE.get_task(
        config={"num_drones": args.drones, "max_episode_steps": args.episode_steps}
    )
    config = ExperimentConfig.get_from_yaml()  # BenchMARL's defaults, then a small budget
    config.max_n_frames = args.frames
    config.on_policy_collected_frames_per_batch = args.frames_per_batch
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_minibatch_size = min(400, args.frames_per_batch)
    config.on_policy_n_minibatch_iters = 2
    config.loggers = []  # csv, wandb, ... as you like
    config.evaluation = False
    config.render = False
    config.create_json = False
    config.checkpoint_interval = 0
    config.checkpoint_at_end = False
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    args.out.mkdir(parents=True, exist_ok=True)
    config.save_folder = str(args.out)

    experiment = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    experiment.run()
    print(f"{experiment.n_iters_performed} iterations, {experiment.total_frames} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

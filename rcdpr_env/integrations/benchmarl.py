"""The cable-transport tasks as a BenchMARL environment (``CableTransportTask``).

BenchMARL builds its environments from ``Task`` enums; PettingZoo's own enum lists only
PettingZoo's bundled games. This module adds ours, on the PettingZoo Parallel env through
TorchRL's ``PettingZooWrapper``, with the global ``state()`` for centralised critics
(MAPPO, MASAC, QMIX's mixer). Every drone is one agent of a single group. The task
config is the env's keyword arguments (``rcdpr_env.parallel_env``)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from rcdpr_env.integrations.benchmarl import CableTransportTask

    task = CableTransportTask.BALANCE.get_task(config={"num_drones": 4})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

Only continuous actions (the cable rates); the episode limit is ``max_episode_steps``
(400 unless the config says otherwise).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import Task
from benchmarl.environments.pettingzoo.common import PettingZooClass
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

import rcdpr_env
from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.scenes import task_names


class CableTransportTaskClass(PettingZooClass):
    """One cable-transport task (``self.name``: the task's name in capitals); the spec
    handling (observation, state, info and action groups) is PettingZoo's."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("the cable-transport tasks have continuous actions only")
        task, config = self.name.lower(), dict(self.config)
        return lambda: PettingZooWrapper(
            rcdpr_env.parallel_env(task, **config),
            return_state=True,
            categorical_actions=False,
            seed=seed,
            device=device,
        )

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(self.config.get("max_episode_steps", MAX_EPISODE_STEPS))

    @staticmethod
    def env_name() -> str:
        return "rcdpr_env"


class _CableTransportTasks(Task):
    """The members' behaviour; :data:`CableTransportTask` adds one member per task."""

    @staticmethod
    def associated_class() -> type[CableTransportTaskClass]:
        return CableTransportTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> CableTransportTaskClass:
        """The task with env keywords ``config`` (the task's defaults when None: there
        is no BenchMARL YAML for these tasks)."""
        return self.associated_class()(name=self.name, config=dict(config or {}))


CableTransportTask = _CableTransportTasks(
    "CableTransportTask",
    {name.upper(): None for name in task_names()},
    module=__name__,
)
"""The tasks of ``rcdpr_env`` as a BenchMARL ``Task`` enum, one member per registered task
(:func:`rcdpr_env.envs.scenes.task_names`, read when this module is imported);
``get_task(config={...})`` passes env keywords."""

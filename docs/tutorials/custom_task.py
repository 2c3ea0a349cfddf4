"""Add a task of your own, outside the package: ``sway``.

A task is three things: a :class:`~rcdpr_env.envs.scenes.Scene` subclass (the payload's
reference per episode, the goal the agents observe, the formation error), a YAML file of
its settings (over ``configs/tasks/defaults.yaml``) and a
:func:`~rcdpr_env.envs.scenes.register_task` call. Once registered it is a task like the
shipped ones: both env APIs, every baseline its scene gives settings for, ``rcdpr-eval``
and ``rcdpr-train`` take its name (in the process that registered it).
``tests/toy/hover.py`` is another such task, which the test suite runs through every layer.
Here the payload sways side to side while the team keeps its resting radius::

    .venv/bin/python docs/tutorials/custom_task.py
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import rcdpr_env
from rcdpr_agents import baselines_for, make_baseline, run_episode
from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import Scene, formation_radius, register_task, task_names
from rcdpr_env.envs.scenes.base import required
from rcdpr_env.sim.references import ReferenceSource, SmoothTrajectory6D
from rcdpr_env.validation import check_keys, positive


class SwayScene(Scene):
    """The payload sways along y by up to ``sway`` m with period ``period`` s; keep the
    resting radius."""

    task = "sway"
    summary = "carry the payload swaying side to side while keeping the resting radius."
    # The settings the task-specific baselines need here (the others need none).
    baseline_options = MappingProxyType(
        {"shrink-bloom": {"schedule": [(2.0, 4.0, 0.05), (6.0, 8.0, -0.05)], "ramp": 0.5},
         "radius-feedback": {}}
    )  # fmt: skip

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        """Read and check the task's ``reference`` and ``goal`` settings (its YAML)."""
        check_keys(reference, ("sway", "period"), "task.reference")
        check_keys(goal, (), "task.goal")
        self.sway = positive(required(reference, "sway", "task.reference"), "task.reference.sway")
        self.period = positive(
            required(reference, "period", "task.reference"), "task.reference.period"
        )

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """This episode's payload reference: a sway of 50-100 % of the amplitude."""
        zeros = np.zeros(3)
        return SmoothTrajectory6D(
            center=self.start,
            amplitude_pos=np.array([0.0, self.sway * rng.uniform(0.5, 1.0), 0.0]),
            amplitude_rpy=zeros,
            period=np.full(6, self.period),
            phases=np.zeros(6),
            ramp_time=1.0,
        )

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """``(target radius, radius − target, 0)``, as ``balance`` observes it."""
        radius = formation_radius(payload_pos, drone_pos)
        return np.array([self.rest_radius, radius - self.rest_radius, 0.0])

    def formation_error(self, t: float, payload_pos: Array, drone_pos: Array) -> float:
        """``|radius − resting radius|`` (m)."""
        return abs(formation_radius(payload_pos, drone_pos) - self.rest_radius)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="env steps per baseline")
    args = parser.parse_args(argv)

    if SwayScene.task not in task_names():
        register_task(SwayScene, Path(__file__).with_name("custom_task.yaml"))
    print("tasks:", ", ".join(task_names()))

    # Both env APIs take its name, and pass their own checkers.
    env = gymnasium.make(rcdpr_env.ENV_ID, task="sway")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    print("Gymnasium:", env.action_space, "observation", obs.shape)
    env.close()
    par = rcdpr_env.parallel_env(task="sway")
    observations, _ = par.reset(seed=0)
    print("PettingZoo:", len(observations), "agents, state", par.state().shape)
    par.close()

    # Every baseline that runs on it (those whose settings its scene gives).
    for name in baselines_for("sway"):
        core = TransportCore("sway")
        stats = run_episode(core, make_baseline(name, "sway"), seed=0, max_steps=args.steps)
        core.close()
        print(
            f"{name:>17}: reward {stats.total_reward:8.2f}, {stats.steps} steps, "
            f"ended: {stats.termination_reason or 'time limit'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""A privileged oracle: the best team shape of a family, chosen per episode by simulating it.

It is an upper reference that shows what internal motions can do on a task, not a
competitor: at :meth:`ShapeOracle.reset` it plays the whole episode ahead on copies of the
env (:func:`play_ahead`: a :func:`copy.deepcopy` of the core just reset steps bit for bit
as the original does on the compiled backend; on the numpy reference, whose copies
rebuild OSQP's workspaces, to about 1e-12 N), once per candidate shape, and keeps the
shape whose episode runs whole with the highest reward (the longest-lived when none runs
whole). It therefore knows everything the env will do: the true payload, the fault, the
gusts to come. Where a task names baselines for it (the scene's
:attr:`~rcdpr_env.envs.scenes.Scene.oracle_motions`: on ``gusts`` the greedy optimiser,
whose motion follows the wind), those motions are candidates too, played ahead the same
way: the oracle then picks, per episode, the best of the shapes and of those motions
(:func:`oracle_for`).

A shape holds every cable, from the moment the task's disturbance starts
(:meth:`rcdpr_env.envs.scenes.Scene.onset`: a drone fault's time, else the start), at a
target direction offset from its rest direction in the action frame: polar angle
``θ_i + shrink + lean · cos(φ_i − heading)`` (rad; ``φ_i`` the rest azimuth), azimuth
unchanged. ``shrink < 0`` turns every cable towards the frame's z axis
(the team shrinks), ``shrink > 0`` away from it; ``lean`` tilts the formation towards
``heading``. The cables are steered there by the offset mode's proportional law
(:meth:`rcdpr_env.envs.actions.ActionInterface.offset_rates`), commanded through the rate
interface as every baseline is (in the offset interface the shape is the action itself).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import Policy, offset_as_rate_actions
from rcdpr_agents.baselines import make_baseline
from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import task_spec

__all__ = ["DEFAULT_SHAPES", "ORACLE", "Shape", "ShapeOracle", "oracle_for"]

ORACLE = "shape-oracle"
"""The oracle's name where policies are named (``rcdpr-eval --policy shape-oracle``)."""


@dataclass(frozen=True)
class Shape:
    """Polar-angle offsets ``shrink + lean · cos(φ_i − heading)`` of every cable (rad)."""

    shrink: float = 0.0
    lean: float = 0.0
    heading: float = 0.0

    def offsets(self, rest_azimuth: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each cable's polar-angle offset (rad) for the cables' rest azimuths."""
        return self.shrink + self.lean * np.cos(rest_azimuth - self.heading)


DEFAULT_SHAPES: tuple[Shape, ...] = (
    Shape(),
    *(Shape(shrink=s) for s in (-0.3, -0.15, 0.15, 0.3)),
    *(Shape(lean=lean, heading=np.radians(h)) for lean in (0.1, 0.2) for h in range(0, 360, 45)),
)
"""The rest shape (eq. 29), four shrinks and blooms, and leans of 0.1 and 0.2 rad in eight
headings: 21 candidates, so 21 episodes played ahead per episode."""


class _HoldShape:
    """Hold the rest shape until ``start`` (s), then steer every cable to ``shape`` (the
    oracle's candidate policy)."""

    def __init__(self, shape: Shape, start: float = 0.0) -> None:
        self.shape = shape
        self.start = start

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Stateless."""

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The action that steers the cables to the shape (module docstring)."""
        offset = np.zeros((core.num_agents, 2))
        if core.loop.sim.time >= self.start:
            offset[:, 1] = self.shape.offsets(core.actions.rest_azimuth) / core.task.max_offset
        return offset_as_rate_actions(core, offset, "the shape oracle")


class ShapeOracle:
    """Privileged upper reference: the best of ``shapes`` (and of ``motions``, named
    baseline factories) for each episode (module docstring)."""

    privileged = True
    """Marks a policy that sees what no agent could (the future, the true parameters)."""

    def __init__(
        self,
        shapes: Sequence[Shape] = DEFAULT_SHAPES,
        motions: Sequence[tuple[str, Callable[[], Policy]]] = (),
    ) -> None:
        if not shapes and not motions:
            raise ValueError("the shape oracle needs at least one shape or motion")
        self.shapes = tuple(shapes)
        self.motions = tuple(motions)
        self._policy: Policy = _HoldShape(self.shapes[0]) if self.shapes else motions[0][1]()
        self._choice: Shape | str = self.shapes[0] if self.shapes else motions[0][0]

    @property
    def shape(self) -> Shape | None:
        """The shape chosen for the current episode (None: one of the motions)."""
        return self._choice if isinstance(self._choice, Shape) else None

    @property
    def choice(self) -> Shape | str:
        """The current episode's choice: a shape, or the name of a motion."""
        return self._choice

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Play the episode ahead once per candidate on copies of ``core`` (and of the
        candidate, reset for it); keep the best, still as it was reset."""
        best: tuple[bool, int, float] | None = None
        onset = core.scene.onset()  # privileged: when the disturbance starts
        candidates: list[tuple[Shape | str, Callable[[], Policy]]] = [
            (shape, partial(_HoldShape, shape, onset)) for shape in self.shapes
        ]
        candidates += list(self.motions)
        for choice, make in candidates:
            policy = make()
            policy.reset(core, seed)
            score = play_ahead(core, policy)
            if best is None or score > best:
                best, self._choice, self._policy = score, choice, policy

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The chosen candidate's action."""
        return np.asarray(self._policy.act(observations, core), dtype=np.float64)


def oracle_for(task: str) -> ShapeOracle:
    """The oracle of ``task``: the default shapes and the task's
    :attr:`~rcdpr_env.envs.scenes.Scene.oracle_motions` (each with its defaults for
    ``task``, :func:`~rcdpr_agents.baselines.make_baseline`)."""
    names = task_spec(task).scene.oracle_motions
    return ShapeOracle(motions=[(name, partial(make_baseline, name, task)) for name in names])


def play_ahead(
    core: TransportCore, policy: Policy, max_steps: int = MAX_EPISODE_STEPS
) -> tuple[bool, int, float]:
    """``(ran whole, steps, reward)`` of ``policy`` (reset for ``core``'s episode) on a
    copy of ``core`` from its present state to the end of the episode (``core`` and
    ``policy``'s caller-visible state are left alone: the policy is copied too)."""
    clone, policy = copy.deepcopy(core), copy.deepcopy(policy)
    obs, total = clone.last_obs, 0.0
    for step in range(max_steps):
        out = clone.step(policy.act(obs, clone))
        total += out.reward
        obs = out.observations
        if out.terminated:
            return False, step + 1, total
    return True, max_steps, total

"""A privileged oracle: the best team shape of a family, chosen per episode by simulating it.

It is an upper reference that shows what internal motions can do on a task, not a
competitor: at :meth:`ShapeOracle.reset` it plays the whole episode ahead on copies of the
env (:func:`play_ahead`: a :func:`copy.deepcopy` of the core just reset steps bit for bit
as the original does on the compiled backend; on the numpy reference, whose copies
rebuild OSQP's workspaces, to about 1e-12 N), once per candidate shape, and keeps the
shape whose episode runs whole with the highest reward (the longest-lived when none runs
whole). It therefore knows everything the env will do: the true payload, the fault, the
gusts to come.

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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import offset_as_rate_actions
from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.core import TransportCore

__all__ = ["DEFAULT_SHAPES", "ORACLE", "Shape", "ShapeOracle"]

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
    """Privileged upper reference: the best of ``shapes`` for each episode (module doc)."""

    privileged = True
    """Marks a policy that sees what no agent could (the future, the true parameters)."""

    def __init__(self, shapes: Sequence[Shape] = DEFAULT_SHAPES) -> None:
        if not shapes:
            raise ValueError("the shape oracle needs at least one shape")
        self.shapes = tuple(shapes)
        self._policy = _HoldShape(self.shapes[0])

    @property
    def shape(self) -> Shape:
        """The shape chosen for the current episode."""
        return self._policy.shape

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Play the episode ahead once per shape on copies of ``core``; keep the best."""
        best: tuple[bool, int, float] | None = None
        onset = core.scene.onset()  # privileged: when the disturbance starts
        for shape in self.shapes:
            candidate = _HoldShape(shape, onset)
            score = play_ahead(core, candidate)
            if best is None or score > best:
                best, self._policy = score, candidate

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The chosen shape's action."""
        return self._policy.act(observations, core)


def play_ahead(
    core: TransportCore, policy: _HoldShape, max_steps: int = MAX_EPISODE_STEPS
) -> tuple[bool, int, float]:
    """``(ran whole, steps, reward)`` of ``policy`` on a copy of ``core`` from its present
    state to the end of the episode (``core`` is left alone)."""
    clone = copy.deepcopy(core)
    obs, total = clone.last_obs, 0.0
    for step in range(max_steps):
        out = clone.step(policy.act(obs, clone))
        total += out.reward
        obs = out.observations
        if out.terminated:
            return False, step + 1, total
    return True, max_steps, total

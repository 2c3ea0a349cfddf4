"""Decentralised feedback baselines: each drone reads one entry of its own observation.

**Tension feedback** (``balance``). Drone i tilts its cable away from the action frame's
z axis (elevation rate, action entry 1) in proportion to how far its commanded tension
sits below the middle of the tension range, and back towards the axis when above it::

    a_i = (0, −k · τ_i),   τ_i = (t_i − t_m) / h   (observation entry 18)

A more tilted cable carries more tension for the same vertical load, so the law drives
every tension towards the middle of its range. It uses one gain, no model and no
communication: the bar a learned per-drone policy has to clear on ``balance``.

**Radius feedback** (``formation``). Every drone tilts its cable towards the action frame's
z axis at a polar-angle rate proportional to the team's radius error, which every agent
observes (goal entry 1, observation entry 23)::

    a_i = (0, −k · (r − r*) / max_rate)   (clipped: a polar rate of at most max_rate)

Shrinking the polar angles shrinks the formation, so the law is a proportional loop on
the radius. All drones command the same rate, so the team stays symmetric as it changes
radius, and the drones' lags behind their anchors cancel in the net force on the payload
(``docs/learning.md``). It needs a goal whose entries are (target radius, radius −
target): it runs on the tasks whose scene lists it in its ``baseline_options``.

**Fault bloom** (``drone_fault``). Every drone moves its cable's target polar angle away
from the action frame's z axis in proportion to the fault severity the health monitor
broadcasts (goal entry 2, observation entry 24: ``0`` while the team is whole)::

    offset target_i = (0, gain · severity)   (rad; offset interface: a_i1 = that / max_offset)

so the team blooms as soon as a drone weakens and the others take its load. It acts in
the offset interface (where it is a residual policy's law) and, as a baseline, through
the rate interface, steering to the same targets by the offset mode's law.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import offset_as_rate_actions
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import observation_slices

TENSION_ENTRY = 18
"""Observation entry of the drone's commanded tension ``(t − t_m)/h``."""

DEFAULT_GAIN = 0.3
"""Chosen on the tuning seeds 10000–10003 of ``balance`` (never the evaluation seeds)."""

RADIUS_ERROR_ENTRY = 23
"""Observation entry of the team's radius error ``r − r*`` (m) on balance and formation."""

DEFAULT_RADIUS_GAIN = 2.0
"""rad/s of polar angle per metre of radius error; the highest episode reward of k in
{1.5, 2, 2.5} on the tuning seeds 10000–10009 of ``formation`` (2.5 ends seed 10008
early; never the evaluation seeds)."""


FAULT_SEVERITY_ENTRY = observation_slices()["goal"].start + 2
"""Observation entry of the fault severity the health monitor broadcasts (``drone_fault``)."""

DEFAULT_FAULT_BLOOM = 0.2
"""rad of polar angle per unit severity: of blooms of 0.1, 0.15, 0.2 and 0.25 rad held
from the fault on, 0.2 kept the most study episodes whole (12 of 12, seeds 31000–31011
of ``drone_fault``; this law at gains 0.2 and 0.25: 12 and 11; never the evaluation
seeds)."""


class EntryFeedback:
    """``a_i = (0, −gain · scale · o_i[entry])``, clipped to [−1, 1]: an elevation (polar)
    rate against one entry of each drone's own observation, no azimuth rate. A base for
    the laws below, which set ``entry`` and ``default_gain``; not a baseline itself.
    ``rcdpr-export`` writes a law of this form into an ONNX graph from these fields."""

    entry: int
    default_gain: float
    action_modes: tuple[str, ...] = ("rate", "polar_rate")
    """The interfaces whose action ``(0, a_1)`` the law gives directly (a residual
    policy's ``action_mode``)."""

    def __init__(self, gain: float | None = None) -> None:
        gain = self.default_gain if gain is None else gain
        if not np.isfinite(gain) or gain <= 0:
            raise ValueError(f"gain must be a finite number > 0, got {gain!r}")
        self.gain = float(gain)

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Stateless: nothing to reset."""

    def scale(self, core: TransportCore) -> float:
        """What turns the entry into an action (1: it is one already)."""
        return 1.0

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The elevation rates of the law (module docstring)."""
        actions = np.zeros((observations.shape[0], 2))
        value = np.asarray(observations[:, self.entry], dtype=float)
        actions[:, 1] = -self.gain * self.scale(core) * value
        return np.clip(actions, -1.0, 1.0)


class TensionFeedback(EntryFeedback):
    """``a_i = (0, −gain · τ_i)`` on each drone's own tension offset (clipped to [−1, 1])."""

    entry = TENSION_ENTRY
    default_gain = DEFAULT_GAIN


class RadiusFeedback(EntryFeedback):
    """``a_i = (0, −gain · (r − r*) / max_rate)``, the same polar rate for every drone
    (clipped to [−1, 1])."""

    entry = RADIUS_ERROR_ENTRY
    default_gain = DEFAULT_RADIUS_GAIN

    def scale(self, core: TransportCore) -> float:
        """1 / max_rate: the gain is in rad/s of polar angle per metre of radius error."""
        return 1.0 / core.task.max_rate


class FaultBloom(EntryFeedback):
    """Offset targets ``(0, gain · severity)`` rad for every drone (module docstring)."""

    entry = FAULT_SEVERITY_ENTRY
    default_gain = DEFAULT_FAULT_BLOOM
    action_modes = ("offset",)

    def scale(self, core: TransportCore) -> float:
        """−1 / max_offset: a positive gain blooms (a positive polar offset)."""
        return -1.0 / core.task.max_offset

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """The offset targets, as the offset interface's actions or the rate interface's."""
        return offset_as_rate_actions(core, super().act(observations, core), "fault-bloom")

"""A control tick's records, and when a run of ticks stops early: the checks, once.

:class:`TickPlan` is what a tick starts from, :class:`TickOutput` what it computed and
measured, :class:`TickRun` what a run of ticks returns. Both tick paths of
:meth:`rcdpr_env.sim.loop.ClosedLoop.run_ticks` (the Python ticks and the compiled run of
:mod:`rcdpr_env.sim.compiled_run`) and the batched ticks of :mod:`rcdpr_env.sim.batch`
call the same two compiled functions after every tick: :func:`is_stable` on MuJoCo's
state and :func:`end_of_tick` on the measured tensions and the tension distribution's
verdict, which runs the slack and infeasibility timers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.control import DroneCommand, DroneStates, PayloadState
from rcdpr_env.core.geometry import Array
from rcdpr_env.core.kinematics import PointKinematics
from rcdpr_env.core.tension import TensionResult
from rcdpr_env.sim.references import PayloadReference

MAX_SPEED = 50.0
"""Any linear (m/s) or angular (rad/s) speed above this counts as a blow-up."""

REASON_NONE, REASON_UNSTABLE, REASON_SLACK, REASON_INFEASIBLE = 0, 1, 2, 3
TICK_REASONS = {
    REASON_UNSTABLE: "unstable",
    REASON_SLACK: "cable_slack",
    REASON_INFEASIBLE: "td_infeasible",
}
"""The reasons a run of ticks stops at, by the code :func:`end_of_tick` returns."""

# Layout of the ``watch`` array :func:`end_of_tick` reads and advances.
_SLACK_TENSION, _SLACK_LIMIT, _INFEASIBLE_LIMIT, SLACK_TIMER, INFEASIBLE_TIMER = range(5)


@dataclass(frozen=True)
class TickPlan:
    """What a tick starts from: its time, the payload reference and the rates ω_n, ω̇_n."""

    time: float
    reference: PayloadReference
    omega_n: Array  # (m, 3)
    omega_n_dot: Array  # (m, 3)


@dataclass(frozen=True)
class TickOutput:
    """Everything one control tick computed and measured (inputs to logs, obs and rewards)."""

    time: float
    reference: PayloadReference
    payload: PayloadState
    drones: DroneStates
    cable_dirs_ref: Array  # (m, 3) N_d used for the anchor references
    cable_dirs: Array  # (m, 3) measured, from B_i to the drone
    cable_dists: Array  # (m,) measured |A_i − B_i|
    anchors_ref: PointKinematics
    wrench_d: Array  # (6,)
    tension: TensionResult
    tension_no_td: Array  # (m,) the λ = 0 solution for the same state
    command: DroneCommand
    tension_meas: Array  # (m,) after the physics steps
    stable: bool


NOT_MEASURED = np.zeros(0)
"""A :class:`TickOutput`'s measured tensions until its physics steps have run."""


@dataclass(frozen=True)
class TickRun:
    """What :meth:`rcdpr_env.sim.loop.ClosedLoop.run_ticks` returns: the last tick's
    output, the reason the run stopped early (None: it ran every tick) and the number of
    ticks it ran."""

    last: TickOutput
    reason: str | None
    ticks: int


@dataclass(frozen=True)
class TickLimits:
    """What ends a run of ticks besides a blow-up: a measured tension below
    ``slack_tension`` N for ``slack_time`` s, or an infeasible tension distribution for
    ``infeasible_time`` s (both continuous). The default never stops."""

    slack_tension: float = 0.0
    slack_time: float = math.inf
    infeasible_time: float = math.inf

    def watch(self, timers: Array) -> Array:
        """The ``watch`` array of :func:`end_of_tick`: these limits, then ``timers``
        (continuous slack time, continuous infeasible time, s)."""
        return np.array(
            [self.slack_tension, self.slack_time, self.infeasible_time, timers[0], timers[1]]
        )


@numba.njit(cache=True)
def is_stable(qpos: Array, qvel: Array, warnings: NDArray[np.int32], badqacc: int) -> bool:
    """True while the state is finite, every speed is at most :data:`MAX_SPEED` and MuJoCo
    raised no bad-acceleration warning (``warnings``: its counters per warning kind)."""
    if not math.isfinite(qpos.sum()):  # a NaN or inf anywhere makes the sum non-finite
        return False
    for v in qvel:
        if not abs(v) <= MAX_SPEED:  # also false for NaN
            return False
    return warnings[badqacc] == 0


@numba.njit(cache=True)
def end_of_tick(stable: bool, measured: Array, feasible: bool, watch: Array, dt: float) -> int:
    """The reason code after a tick of ``dt`` s (:data:`TICK_REASONS`; 0: go on).

    ``watch`` is :meth:`TickLimits.watch`'s array; its two timers are advanced in place
    (reset to 0 by a tick without slack, resp. with a feasible distribution).
    """
    if not stable or not np.isfinite(measured).all():
        return REASON_UNSTABLE
    slack = measured.min() < watch[_SLACK_TENSION]
    watch[SLACK_TIMER] = watch[SLACK_TIMER] + dt if slack else 0.0
    if watch[SLACK_TIMER] >= watch[_SLACK_LIMIT] - 1e-9:
        return REASON_SLACK
    watch[INFEASIBLE_TIMER] = watch[INFEASIBLE_TIMER] + dt if not feasible else 0.0
    if watch[INFEASIBLE_TIMER] >= watch[_INFEASIBLE_LIMIT] - 1e-9:
        return REASON_INFEASIBLE
    return REASON_NONE

"""An env step's control ticks in one compiled call: controller, physics and tick checks.

:func:`run_ticks` is what :meth:`TransportCore.step` does tick by tick in Python
(:meth:`ClosedLoop.tick` then :meth:`TransportCore.tick_reason`), for up to
``control_ticks_per_step`` ticks: advance the rate filter (:func:`_filtered_rates`), run
the compiled controller (:func:`tick_from_state`), write thrusts and torques into
``ctrl``, call MuJoCo's ``mj_step`` ``substeps`` times (:mod:`rcdpr_env.sim.native`),
check the state as :meth:`Simulator.is_stable` does, read the tension sensors and run
the slack and infeasibility timers, stopping at the first tick with a reason. The
arithmetic is the same compiled code in the same order, so the trajectory is the same
bit for bit (tested against the Python path). It holds no GIL: the batched vector env
runs its teams' steps on several threads.

Used with ``backend: numba``, the geometric attitude law and the slack cable model
(tension sensors); other set-ups tick in Python.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.compiled_tick import Index, tick_from_state
from rcdpr_env.sim.simulator import MAX_SPEED
from rcdpr_env.sim.strategies import _filtered_rates

REASON_NONE, REASON_UNSTABLE, REASON_SLACK, REASON_INFEASIBLE = 0, 1, 2, 3
TICK_REASONS = {
    REASON_UNSTABLE: "unstable",
    REASON_SLACK: "cable_slack",
    REASON_INFEASIBLE: "td_infeasible",
}
"""The reasons :func:`run_ticks` can stop at, by code (those of ``TransportCore.tick_reason``)."""


@numba.njit(cache=True)
def _is_stable(qpos: Array, qvel: Array, warnings: NDArray[np.int32], badqacc: int) -> bool:
    """:meth:`Simulator.is_stable` on the raw arrays."""
    if not math.isfinite(qpos.sum()):
        return False
    for v in qvel:
        if not abs(v) <= MAX_SPEED:  # also false for NaN
            return False
    return warnings[badqacc] == 0


@numba.njit(cache=True, nogil=True)
def run_ticks(
    mj_step,  # ctypes mj_step(const mjModel*, mjData*)
    model_ptr: int,
    data_ptr: int,
    qpos: Array,
    qvel: Array,
    ctrl: Array,
    sensordata: Array,
    warnings: NDArray[np.int32],
    badqacc: int,
    thrust_idx: Index,
    torque_idx: Index,
    tension_idx: Index,
    payload_qv: Index,
    drone_q: Index,
    drone_v: Index,
    substeps: int,
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    rate: Array,
    rate_dot: Array,
    target: Array,
    natural_freq: float,
    payload_frame: bool,
    n_ref: Array,
    control_dt: float,
    design: tuple[Array, ...],
    lam: Array,
    t_relax: Array,
    watch: Array,  # slack tension, slack time limit, infeasible time limit, then the two timers
):
    """Up to ``len(ref_pos)`` ticks (tick k follows the payload reference ``ref_*[k]``).

    ``watch`` holds ``[slack_tension, slack_limit, infeasible_limit, slack_time,
    infeasible_time]``; the two timers are advanced in place. Returns ``(ticks run,
    reason code, the last tick's outputs (the fields of TickResult), the last tick's
    ω_n and ω̇_n, the N_d it started from, the filter's rate and rate_dot after it, stable)``.
    """
    m = n_ref.shape[0]
    ticks = ref_pos.shape[0]
    reason = REASON_NONE
    stable = True
    n_used = n_ref.copy()
    done = 0
    for k in range(ticks):
        omega_n, omega_n_dot, rate, rate_dot = _filtered_rates(
            rate, rate_dot, target, natural_freq, control_dt, payload_frame,
            ref_rot[k], ref_vel[k][3:], ref_acc[k][3:],
        )  # fmt: skip
        out = tick_from_state(
            qpos, qvel, payload_qv, drone_q, drone_v, ref_pos[k], ref_rot[k], ref_vel[k],
            ref_acc[k], omega_n, omega_n_dot, n_ref, control_dt, design, lam, t_relax,
        )  # fmt: skip
        lam, t_relax = out[23], out[24]
        thrust, torque = out[21], out[22]
        for i in range(m):
            ctrl[thrust_idx[i]] = thrust[i]
            for a in range(3):
                ctrl[torque_idx[i, a]] = torque[i, a]
        for _ in range(substeps):
            mj_step(model_ptr, data_ptr)
        done = k + 1
        stable = _is_stable(qpos, qvel, warnings, badqacc)
        n_used = n_ref
        n_ref = out[25]
        measured = sensordata[tension_idx]
        if not stable or not np.isfinite(measured).all():
            reason = REASON_UNSTABLE
            break
        watch[3] = watch[3] + control_dt if measured.min() < watch[0] else 0.0
        if watch[3] >= watch[1] - 1e-9:
            reason = REASON_SLACK
            break
        watch[4] = watch[4] + control_dt if not out[16] else 0.0
        if watch[4] >= watch[2] - 1e-9:
            reason = REASON_INFEASIBLE
            break
    return done, reason, out, omega_n, omega_n_dot, n_used, rate, rate_dot, stable

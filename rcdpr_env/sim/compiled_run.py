"""A run of control ticks with their physics in one compiled call: what
:meth:`rcdpr_env.sim.loop.ClosedLoop.run_ticks` does tick by tick in Python.

For up to ``len(ref_pos)`` ticks, :func:`run_compiled` advances the rate filter of
:class:`rcdpr_env.sim.strategies.FilteredRates` (:func:`_filtered_rates`), runs the compiled
controller (:func:`rcdpr_env.sim.compiled_tick.tick_from_state`), writes thrusts and
torques into ``ctrl``, calls MuJoCo's ``mj_step`` ``substeps`` times
(:mod:`rcdpr_env.sim.native`) and runs the checks of :mod:`rcdpr_env.sim.ticks`, stopping
at the first tick with a reason. The arithmetic is the same compiled code in the same
order as the Python ticks', so the trajectory is the same bit for bit (tested). It holds
no GIL: the batched vector env runs several teams' runs on threads.

Used with ``backend: numba``, the geometric attitude law, the slack cable model (tension
sensors) and the filtered rates of the envs; other set-ups tick in Python.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.compiled_tick import Index, tick_from_state
from rcdpr_env.sim.strategies import _filtered_rates
from rcdpr_env.sim.ticks import REASON_NONE, end_of_tick, is_stable


@numba.njit(cache=True, nogil=True)
def run_compiled(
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
    watch: Array,  # rcdpr_env.sim.ticks.TickLimits.watch
):
    """Up to ``len(ref_pos)`` ticks (tick k follows the payload reference ``ref_*[k]``).

    ``watch`` is :meth:`rcdpr_env.sim.ticks.TickLimits.watch`'s array; its two timers
    are advanced in place. Returns ``(ticks run, reason code, the last tick's outputs
    (the fields of TickResult), the last tick's ω_n and ω̇_n, the N_d it started from,
    the filter's rate and rate_dot after it, stable)``.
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
        stable = is_stable(qpos, qvel, warnings, badqacc)
        n_used = n_ref
        n_ref = out[25]
        reason = end_of_tick(stable, sensordata[tension_idx], out[16], watch, control_dt)
        if reason != REASON_NONE:
            break
    return done, reason, out, omega_n, omega_n_dot, n_used, rate, rate_dot, stable

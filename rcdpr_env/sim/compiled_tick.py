"""The compiled tick as the simulator runs it: MuJoCo's state in, the named outputs out.

:func:`tick_from_state` reads the payload's and the drones' free joints from ``qpos`` /
``qvel`` (:func:`read_state`: position, then the w-x-y-z quaternion; linear velocity, then
the body-frame angular velocity, at the addresses the simulator gives), runs
:func:`rcdpr_env.core.control_kernels.control_tick` and integrates ``N_d``
(:func:`~rcdpr_env.core.control_kernels.rotate_directions`), in one numba call;
:func:`tick_batch` does it for K systems of one design. The interface is named:
:class:`TickInputs` in (then the design constants and the warm starts), :class:`TickResult`
out. MuJoCo itself is not imported: the layout is MuJoCo's free joint's.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.control_kernels import control_tick, rotate_directions
from rcdpr_env.core.geometry import Array
from rcdpr_env.core.tension_kernels import _matvec

Index = NDArray[np.int64]
"""Addresses into MuJoCo's arrays."""

Addresses = tuple[Index, Index, Index]
"""``qpos``/``qvel`` addresses the compiled tick reads: the payload's ``[qpos, qvel]``,
the drones' ``qpos``, the drones' ``qvel``."""


class TickInputs(NamedTuple):
    """The per-tick inputs of :func:`tick_from_state`, in its argument order (the design
    constants, then the warm starts, follow them). For :func:`tick_batch` the fields
    of :data:`PER_SYSTEM_INPUTS` carry a leading axis of length K; the rest are shared."""

    qpos: Array
    qvel: Array
    payload_address: Index  # [qpos address, qvel address] of the payload's free joint
    drone_qpos: Index  # (m,) qpos addresses of the drones' free joints
    drone_qvel: Index  # (m,) qvel addresses
    ref_position: Array
    ref_rotation: Array
    ref_velocity: Array
    ref_acceleration: Array
    omega_n: Array  # (m, 3) cable rates
    omega_n_dot: Array
    n_ref: Array  # (m, 3) reference cable directions
    control_dt: float


PER_SYSTEM_INPUTS = (
    "qpos",
    "qvel",
    "ref_position",
    "ref_rotation",
    "ref_velocity",
    "ref_acceleration",
    "omega_n",
    "omega_n_dot",
    "n_ref",
)
"""The :class:`TickInputs` that differ from system to system (the rest: one design's)."""


class TickResult(NamedTuple):
    """The outputs of :func:`tick_from_state` by name: the state read, the controller's
    quantities (:func:`control_tick`), the tension solver's warm starts and ``N_d`` for
    the next tick. :func:`tick_batch` returns the same, each stacked on a leading axis."""

    payload_position: Array
    payload_rotation: Array
    payload_twist: Array
    drone_position: Array
    drone_velocity: Array
    drone_rotation: Array
    drone_body_rate: Array
    anchor_position: Array  # the reference anchors and their derivatives
    anchor_velocity: Array
    anchor_acceleration: Array
    cable_dirs: Array  # measured
    cable_dists: Array
    wrench_d: Array
    wrench_map: Array  # A = S Jᵀ
    wrench_target: Array  # f = S f_d
    tensions: Array
    feasible: bool
    rank_deficient: bool
    iterations: int
    tension_no_td: Array
    force: Array  # each drone's desired force
    thrust: Array
    torque: Array
    lam: Array  # warm starts of the next tick
    t_relaxed: Array
    n_next: Array  # N_d and its rate after this tick
    n_dot_next: Array


@numba.njit(cache=True)
def _quat_rotation(q: Array) -> Array:
    """Rotation of a unit quaternion (w, x, y, z), as ``geometry.quat_to_rotation(q, False)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


@numba.njit(cache=True)
def read_state(qpos: Array, qvel: Array, payload_qv: Index, drone_q: Index, drone_v: Index):
    """Payload and drone states from ``qpos``/``qvel`` (``Simulator.payload_state`` and
    ``drone_states``): ``(pay_pos, pay_rot, pay_twist, drone_pos, drone_vel, drone_rot,
    drone_rate)``, the payload twist world-frame, the drone rates body-frame."""
    pq, pv = payload_qv[0], payload_qv[1]
    pay_pos = qpos[pq : pq + 3].copy()
    pay_rot = _quat_rotation(qpos[pq + 3 : pq + 7])
    pay_twist = np.empty(6)
    pay_twist[:3] = qvel[pv : pv + 3]
    pay_twist[3:] = _matvec(pay_rot, qvel[pv + 3 : pv + 6].copy())
    m = drone_q.shape[0]
    drone_pos = np.empty((m, 3))
    drone_vel = np.empty((m, 3))
    drone_rot = np.empty((m, 3, 3))
    drone_rate = np.empty((m, 3))
    for i in range(m):
        q, v = drone_q[i], drone_v[i]
        drone_pos[i] = qpos[q : q + 3]
        drone_rot[i] = _quat_rotation(qpos[q + 3 : q + 7])
        drone_vel[i] = qvel[v : v + 3]
        drone_rate[i] = qvel[v + 3 : v + 6]
    return pay_pos, pay_rot, pay_twist, drone_pos, drone_vel, drone_rot, drone_rate


@numba.njit(cache=True)
def tick_from_state(
    qpos: Array,
    qvel: Array,
    payload_qv: Index,
    drone_q: Index,
    drone_v: Index,
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    omega_n: Array,
    omega_n_dot: Array,
    n_ref: Array,
    dt: float,
    design: tuple[Array, ...],  # attach_local … t_upper, scalars: control_tick's
    lam0: Array,
    t_relax0: Array,
):
    """:func:`read_state`, :func:`control_tick` and :func:`rotate_directions` in one call.

    Returns the 7 state arrays of :func:`read_state`, the 18 outputs of
    :func:`control_tick`, then ``n_ref`` and ``ṅ_ref`` for the next tick: the fields of
    :class:`TickResult`, in order.
    """
    state = read_state(qpos, qvel, payload_qv, drone_q, drone_v)
    control = control_tick(  # type: ignore[call-arg]  # numba stub: *design looks unbounded
        ref_pos,
        ref_rot,
        ref_vel,
        ref_acc,
        omega_n,
        omega_n_dot,
        n_ref,
        state[0],
        state[1],
        state[2],
        state[3],
        state[4],
        state[5],
        state[6],
        *design,
        lam0,
        t_relax0,
    )
    n_next, n_dot_next = rotate_directions(n_ref, omega_n, dt)
    return state + control + (n_next, n_dot_next)


@numba.njit(cache=True)
def tick_batch(
    qpos: Array,
    qvel: Array,
    payload_qv: Index,
    drone_q: Index,
    drone_v: Index,
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    omega_n: Array,
    omega_n_dot: Array,
    n_ref: Array,
    dt: float,
    design: tuple[Array, ...],  # attach_local … t_upper, scalars: control_tick's
    lam0: Array,
    t_relax0: Array,
):
    """:func:`tick_from_state` for K systems of one design, stacked on a leading axis.

    Every per-system input (``qpos`` … ``n_ref``, ``lam0``, ``t_relax0``) has a leading
    axis of length K; the design constants are shared. Returns the 27 outputs of
    :func:`tick_from_state`, each stacked to ``(K, ...)``; system k's slice is exactly
    what :func:`tick_from_state` gives for it alone.
    """
    K, m, ns = n_ref.shape[0], n_ref.shape[1], lam0.shape[1]
    pay_pos, pay_rot, pay_twist = np.empty((K, 3)), np.empty((K, 3, 3)), np.empty((K, 6))
    d_pos, d_vel, d_rot, d_rate = (
        np.empty((K, m, 3)),
        np.empty((K, m, 3)),
        np.empty((K, m, 3, 3)),
        np.empty((K, m, 3)),
    )
    a_pos, a_vel, a_acc = np.empty((K, m, 3)), np.empty((K, m, 3)), np.empty((K, m, 3))
    dirs, dists, wrench = np.empty((K, m, 3)), np.empty((K, m)), np.empty((K, 6))
    A, f, tens = np.empty((K, ns, m)), np.empty((K, ns)), np.empty((K, m))
    feas, rank_def = np.empty(K, dtype=np.bool_), np.empty(K, dtype=np.bool_)
    iters = np.empty(K, dtype=np.int64)
    no_td, force = np.empty((K, m)), np.empty((K, m, 3))
    thrust, torque = np.empty((K, m)), np.empty((K, m, 3))
    lam, t_relax = np.empty((K, ns)), np.empty((K, m))
    n_next, n_dot = np.empty((K, m, 3)), np.empty((K, m, 3))
    for k in range(K):
        o = tick_from_state(
            qpos[k],
            qvel[k],
            payload_qv,
            drone_q,
            drone_v,
            ref_pos[k],
            ref_rot[k],
            ref_vel[k],
            ref_acc[k],
            omega_n[k],
            omega_n_dot[k],
            n_ref[k],
            dt,
            design,
            lam0[k],
            t_relax0[k],
        )
        pay_pos[k], pay_rot[k], pay_twist[k] = o[0], o[1], o[2]
        d_pos[k], d_vel[k], d_rot[k], d_rate[k] = o[3], o[4], o[5], o[6]
        a_pos[k], a_vel[k], a_acc[k] = o[7], o[8], o[9]
        dirs[k], dists[k], wrench[k] = o[10], o[11], o[12]
        A[k], f[k], tens[k] = o[13], o[14], o[15]
        feas[k], rank_def[k], iters[k] = o[16], o[17], o[18]
        no_td[k], force[k], thrust[k], torque[k] = o[19], o[20], o[21], o[22]
        lam[k], t_relax[k] = o[23], o[24]
        n_next[k], n_dot[k] = o[25], o[26]
    return (
        pay_pos,
        pay_rot,
        pay_twist,
        d_pos,
        d_vel,
        d_rot,
        d_rate,
        a_pos,
        a_vel,
        a_acc,
        dirs,
        dists,
        wrench,
        A,
        f,
        tens,
        feas,
        rank_def,
        iters,
        no_td,
        force,
        thrust,
        torque,
        lam,
        t_relax,
        n_next,
        n_dot,
    )

"""Compiled mirror (numba) of one controller tick: :mod:`rcdpr_env.core.kinematics`,
:mod:`rcdpr_env.core.control` and the tension distribution, for plain float64 arrays.

:func:`control_tick` does what ``ClosedLoop.control`` does with the numpy core:
reference anchors, the task-space wrench (eq. 23), the tension distribution
(:func:`rcdpr_env.core.tension_kernels.solve_tensions`), the λ = 0 tensions, the drone
forces and the geometric (SE(3)) attitude law; :func:`rotate_directions` is
:func:`rcdpr_env.core.kinematics.integrate_directions`. The numpy functions stay the
readable reference; these repeat their maths statement by statement (same branches, same
tolerances), so the two agree to round-off. Compiled with ``cache=True``: the first call
in a fresh environment compiles (seconds) and writes the machine code beside this file.
"""

from __future__ import annotations

import numba
import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.core.tension_kernels import _cross, _log_so3, _matmul, _matvec, solve_tensions

# Layout of the ``scalars`` vector of :func:`control_tick`.
S_MASS, S_GRAVITY, S_DRONE_KP, S_DRONE_KD, S_ATT_KR, S_ATT_KOMEGA = 0, 1, 2, 3, 4, 5
S_MAX_THRUST, S_RELAX_WEIGHT = 6, 7
NUM_SCALARS = 8


@numba.njit(cache=True)
def control_tick(
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    omega_n: Array,
    omega_n_dot: Array,
    n_ref: Array,
    pay_pos: Array,
    pay_rot: Array,
    pay_twist: Array,
    drone_pos: Array,
    drone_vel: Array,
    drone_rot: Array,
    drone_rate: Array,
    attach_local: Array,
    lengths: Array,
    selection: Array,
    com: Array,
    inertia_com: Array,
    payload_kp: Array,
    payload_kd: Array,
    drone_mass: Array,
    drone_inertia: Array,
    max_torque: Array,
    yaw_d: Array,
    t_lower: Array,
    t_upper: Array,
    scalars: Array,
    lam0: Array,
    t_relax0: Array,
):
    """One controller tick (``ClosedLoop.control`` with the geometric attitude law).

    Returns ``(anchor_pos, anchor_vel, anchor_acc, cable_dirs, cable_dists, wrench_d, A, f,
    tensions, feasible, rank_deficient, iterations, tension_no_td, force, thrust, torque,
    lam, t_relaxed)``; ``lam``/``t_relaxed`` are the updated warm starts.
    """
    m = n_ref.shape[0]
    ns = selection.shape[0]
    mass = scalars[S_MASS]
    g = scalars[S_GRAVITY]

    # Reference anchors (attachment_kinematics, cable_direction_rates, anchor_kinematics).
    anchor_pos = np.empty((m, 3))
    anchor_vel = np.empty((m, 3))
    anchor_acc = np.empty((m, 3))
    w0, w1, w2 = ref_vel[3], ref_vel[4], ref_vel[5]
    a0, a1, a2 = ref_acc[3], ref_acc[4], ref_acc[5]
    for i in range(m):
        b = np.empty(3)
        for r in range(3):
            b[r] = (
                attach_local[i, 0] * ref_rot[r, 0]
                + attach_local[i, 1] * ref_rot[r, 1]
                + attach_local[i, 2] * ref_rot[r, 2]
            )
        wb = _cross(w0, w1, w2, b[0], b[1], b[2])
        ab = _cross(a0, a1, a2, b[0], b[1], b[2])
        wwb = _cross(w0, w1, w2, wb[0], wb[1], wb[2])
        n0, n1, n2 = n_ref[i, 0], n_ref[i, 1], n_ref[i, 2]
        o0, o1, o2 = omega_n[i, 0], omega_n[i, 1], omega_n[i, 2]
        d0, d1, d2 = omega_n_dot[i, 0], omega_n_dot[i, 1], omega_n_dot[i, 2]
        nd = _cross(o0, o1, o2, n0, n1, n2)
        c1 = _cross(d0, d1, d2, n0, n1, n2)
        c2 = _cross(o0, o1, o2, nd[0], nd[1], nd[2])
        rho = lengths[i]
        for r in range(3):
            xi = ref_pos[r] + b[r]
            xi_dot = ref_vel[r] + wb[r]
            xi_ddot = ref_acc[r] + ab[r] + wwb[r]
            anchor_pos[i, r] = xi + rho * n_ref[i, r]
            anchor_vel[i, r] = xi_dot + rho * nd[r]
            anchor_acc[i, r] = xi_ddot + rho * (c1[r] + c2[r])

    # Measured cables (Simulator.attachment_points, cable_directions) and J_R.
    cable_dirs = np.empty((m, 3))
    cable_dists = np.empty(m)
    J = np.empty((m, 6))
    for i in range(m):
        att = np.empty(3)
        for r in range(3):
            att[r] = pay_pos[r] + (
                attach_local[i, 0] * pay_rot[r, 0]
                + attach_local[i, 1] * pay_rot[r, 1]
                + attach_local[i, 2] * pay_rot[r, 2]
            )
        e0 = drone_pos[i, 0] - att[0]
        e1 = drone_pos[i, 1] - att[1]
        e2 = drone_pos[i, 2] - att[2]
        dist = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        cable_dists[i] = dist
        cable_dirs[i, 0] = e0 / dist
        cable_dirs[i, 1] = e1 / dist
        cable_dirs[i, 2] = e2 / dist
        bx = _cross(
            att[0] - pay_pos[0],
            att[1] - pay_pos[1],
            att[2] - pay_pos[2],
            cable_dirs[i, 0],
            cable_dirs[i, 1],
            cable_dirs[i, 2],
        )
        for r in range(3):
            J[i, r] = cable_dirs[i, r]
            J[i, 3 + r] = bx[r]

    # Task-space wrench (task_space_wrench, payload_terms).
    error = np.empty(6)
    for r in range(3):
        error[r] = ref_pos[r] - pay_pos[r]
    error[3:] = _log_so3(_matmul(ref_rot, pay_rot.T.copy()))
    accel_cmd = ref_acc + payload_kd * (ref_vel - pay_twist) + payload_kp * error
    c = _matvec(pay_rot, com)
    cx = np.zeros((3, 3))
    cx[0, 1] = -c[2]
    cx[0, 2] = c[1]
    cx[1, 0] = c[2]
    cx[1, 2] = -c[0]
    cx[2, 0] = -c[1]
    cx[2, 1] = c[0]
    Hb = _matmul(_matmul(pay_rot, inertia_com), pay_rot.T.copy()) + _matmul(mass * cx, cx.T.copy())
    B = np.empty((6, 6))
    B[:3, :3] = mass * np.eye(3)
    B[:3, 3:] = (mass * cx).T
    B[3:, :3] = mass * cx
    B[3:, 3:] = Hb
    om0, om1, om2 = pay_twist[3], pay_twist[4], pay_twist[5]
    oc = _cross(om0, om1, om2, c[0], c[1], c[2])
    ooc = _cross(om0, om1, om2, oc[0], oc[1], oc[2])
    Ho = _matvec(Hb, pay_twist[3:].copy())
    oHo = _cross(om0, om1, om2, Ho[0], Ho[1], Ho[2])
    bias = np.array([mass * ooc[0], mass * ooc[1], mass * ooc[2], oHo[0], oHo[1], oHo[2]])
    g_L = np.array([0.0, 0.0, -mass * g, -mass * c[1] * g, mass * c[0] * g, 0.0])
    wrench_d = _matvec(B, accel_cmd) + bias - g_L

    # Tension distribution on A = S J_Rᵀ, f = S f_d.
    A = np.empty((ns, m))
    f = np.empty(ns)
    for a in range(ns):
        s = 0.0
        for k in range(6):
            s += selection[a, k] * wrench_d[k]
        f[a] = s
        for j in range(m):
            s = 0.0
            for k in range(6):
                s += selection[a, k] * J[j, k]
            A[a, j] = s
    tensions, feasible, rank_def, iters, lam, t_relaxed, t_no_td = solve_tensions(
        A, f, t_lower, t_upper, scalars[S_RELAX_WEIGHT], lam0, t_relax0
    )

    # Drone forces (drone_force) and the geometric attitude law (geometric_attitude).
    kp, kd = scalars[S_DRONE_KP], scalars[S_DRONE_KD]
    k_rot, k_rate = scalars[S_ATT_KR], scalars[S_ATT_KOMEGA]
    max_thrust = scalars[S_MAX_THRUST]
    force = np.empty((m, 3))
    thrust = np.empty(m)
    torque = np.empty((m, 3))
    grav = np.array([0.0, 0.0, g])
    for i in range(m):
        for r in range(3):
            y_ddot = (
                anchor_acc[i, r]
                + kd * (anchor_vel[i, r] - drone_vel[i, r])
                + kp * (anchor_pos[i, r] - drone_pos[i, r])
            )
            force[i, r] = drone_mass[i] * (y_ddot + grav[r]) + tensions[i] * cable_dirs[i, r]
        F0, F1, F2 = force[i, 0], force[i, 1], force[i, 2]
        nF = np.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
        b30, b31, b32 = F0 / nF, F1 / nF, F2 / nF
        h = _cross(b30, b31, b32, np.cos(yaw_d[i]), np.sin(yaw_d[i]), 0.0)
        nh = np.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
        b20, b21, b22 = h[0] / nh, h[1] / nh, h[2] / nh
        b1 = _cross(b20, b21, b22, b30, b31, b32)
        Rd = np.empty((3, 3))
        Rd[0, 0], Rd[1, 0], Rd[2, 0] = b1[0], b1[1], b1[2]
        Rd[0, 1], Rd[1, 1], Rd[2, 1] = b20, b21, b22
        Rd[0, 2], Rd[1, 2], Rd[2, 2] = b30, b31, b32
        R = drone_rot[i]
        thrust[i] = F0 * R[0, 2] + F1 * R[1, 2] + F2 * R[2, 2]
        M = np.empty((3, 3))
        for a in range(3):
            for b_ in range(3):
                s1 = 0.0
                s2 = 0.0
                for k in range(3):
                    s1 += Rd[k, a] * R[k, b_]
                    s2 += R[k, a] * Rd[k, b_]
                M[a, b_] = s1 - s2
        e_rot0 = 0.5 * (0.5 * (M[2, 1] - M[1, 2]))
        e_rot1 = 0.5 * (0.5 * (M[0, 2] - M[2, 0]))
        e_rot2 = 0.5 * (0.5 * (M[1, 0] - M[0, 1]))
        o0, o1, o2 = drone_rate[i, 0], drone_rate[i, 1], drone_rate[i, 2]
        gyro = _cross(
            o0, o1, o2, drone_inertia[0] * o0, drone_inertia[1] * o1, drone_inertia[2] * o2
        )
        tq0 = -k_rot * e_rot0 - k_rate * o0 + gyro[0]
        tq1 = -k_rot * e_rot1 - k_rate * o1 + gyro[1]
        tq2 = -k_rot * e_rot2 - k_rate * o2 + gyro[2]
        thrust[i] = min(max(thrust[i], 0.0), max_thrust)
        torque[i, 0] = min(max(tq0, -max_torque[0]), max_torque[0])
        torque[i, 1] = min(max(tq1, -max_torque[1]), max_torque[1])
        torque[i, 2] = min(max(tq2, -max_torque[2]), max_torque[2])

    return (
        anchor_pos,
        anchor_vel,
        anchor_acc,
        cable_dirs,
        cable_dists,
        wrench_d,
        A,
        f,
        tensions,
        feasible,
        rank_def,
        iters,
        t_no_td,
        force,
        thrust,
        torque,
        lam,
        t_relaxed,
    )


@numba.njit(cache=True)
def rotate_directions(n: Array, omega_n: Array, dt: float):
    """:func:`rcdpr_env.core.kinematics.integrate_directions` and ``ṅ = ω × n`` after it."""
    m = n.shape[0]
    n_next = np.empty((m, 3))
    n_dot = np.empty((m, 3))
    for i in range(m):
        p0, p1, p2 = omega_n[i, 0] * dt, omega_n[i, 1] * dt, omega_n[i, 2] * dt
        theta = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        if theta < 1e-8:
            a = 1.0 - theta**2 / 6.0
            b = 0.5 - theta**2 / 24.0
        else:
            a = np.sin(theta) / theta
            b = (1.0 - np.cos(theta)) / theta**2
        v0, v1, v2 = n[i, 0], n[i, 1], n[i, 2]
        k1 = _cross(p0, p1, p2, v0, v1, v2)
        k2 = _cross(p0, p1, p2, k1[0], k1[1], k1[2])
        r0 = v0 + a * k1[0] + b * k2[0]
        r1 = v1 + a * k1[1] + b * k2[1]
        r2 = v2 + a * k1[2] + b * k2[2]
        norm = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        n_next[i, 0], n_next[i, 1], n_next[i, 2] = r0 / norm, r1 / norm, r2 / norm
        o0, o1, o2 = omega_n[i, 0], omega_n[i, 1], omega_n[i, 2]
        c = _cross(o0, o1, o2, n_next[i, 0], n_next[i, 1], n_next[i, 2])
        n_dot[i, 0], n_dot[i, 1], n_dot[i, 2] = c[0], c[1], c[2]
    return n_next, n_dot

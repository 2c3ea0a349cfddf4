"""Compiled fast path of one control tick (numba), mirroring the numpy core exactly.

:func:`control_tick` is a single ``numba.njit`` function that does, for plain float64
arrays, what ``ClosedLoop.control`` does with the numpy core: reference anchors
(:mod:`rcdpr_env.core.kinematics`), the task-space wrench
(:func:`rcdpr_env.core.control.task_space_wrench`), the tension distribution (the same
exact dual semismooth Newton as :func:`rcdpr_env.core.tension.dual_newton`, warm start,
cold retry, same tolerances and :data:`~rcdpr_env.core.tension.STALL_ACCEPT`; and the
relaxed problem by the same primal active-set :func:`~rcdpr_env.core.tension.box_qp`),
the λ = 0 pseudo-inverse tensions, the drone forces and the geometric (SE(3)) attitude
law. The numpy functions stay the readable reference; this module repeats their maths
statement by statement (same branches, same tolerances), so the two agree to round-off.

Compiled with ``cache=True``: the first call in a fresh environment compiles (seconds)
and writes the machine code next to this file; later processes load it from disk.
No MuJoCo here.
"""

from __future__ import annotations

import numba
import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.core.tension import RANK_TOL, STALL_ACCEPT

# Layout of the ``scalars`` vector of :func:`control_tick`.
S_MASS, S_GRAVITY, S_DRONE_KP, S_DRONE_KD, S_ATT_KR, S_ATT_KOMEGA = 0, 1, 2, 3, 4, 5
S_MAX_THRUST, S_T_MIN, S_T_MAX, S_RELAX_WEIGHT = 6, 7, 8, 9
NUM_SCALARS = 10

DUAL_MAX_ITER = 40
DUAL_TOL = 1e-11
BOX_MAX_ITER = 200


# ----------------------------------------------------------------------------- small maths


@numba.njit(cache=True, inline="always")
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _log_so3(R: Array) -> Array:
    """:func:`rcdpr_env.core.geometry.log_so3`, same branches."""
    axis_part = np.empty(3)
    axis_part[0] = 0.5 * (R[2, 1] - R[1, 2])
    axis_part[1] = 0.5 * (R[0, 2] - R[2, 0])
    axis_part[2] = 0.5 * (R[1, 0] - R[0, 1])
    sin_theta = np.sqrt(axis_part[0] ** 2 + axis_part[1] ** 2 + axis_part[2] ** 2)
    theta = np.arctan2(sin_theta, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0)
    if theta < 1e-8:
        return axis_part
    if np.pi - theta < 1e-3:
        c = np.cos(theta)
        B = ((R + R.T) / 2.0 - c * np.eye(3)) / (1.0 - c)
        k = 0
        for j in range(1, 3):
            if B[j, j] > B[k, k]:
                k = j
        axis = B[:, k] / np.sqrt(B[k, k])
        if axis[0] * axis_part[0] + axis[1] * axis_part[1] + axis[2] * axis_part[2] < 0:
            axis = -axis
        return theta * axis
    return theta / sin_theta * axis_part


@numba.njit(cache=True)
def _matmul(A: Array, B: Array) -> Array:
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for p in range(k):
                s += A[i, p] * B[p, j]
            out[i, j] = s
    return out


@numba.njit(cache=True)
def _matvec(A: Array, x: Array) -> Array:
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for p in range(k):
            s += A[i, p] * x[p]
        out[i] = s
    return out


@numba.njit(cache=True)
def _rmatvec(A: Array, x: Array) -> Array:
    """``Aᵀ x``."""
    n, m = A.shape
    out = np.zeros(m)
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += A[i, j] * x[i]
        out[j] = s
    return out


# ----------------------------------------------------------------------------- tensions


@numba.njit(cache=True)
def _dual_evaluate(A: Array, f: Array, t_mid: float, t_lo: float, t_hi: float, lam: Array):
    m = A.shape[1]
    z = _rmatvec(A, lam)
    t = np.empty(m)
    dd = 0.0
    for j in range(m):
        z[j] += t_mid
        t[j] = min(max(z[j], t_lo), t_hi)
        d = t[j] - t_mid
        dd += d * d
    r = _matvec(A, t) - f  # A t − f
    grad = -r
    value = 0.5 * dd - np.dot(lam, r)
    return z, t, grad, value


@numba.njit(cache=True)
def dual_newton(A: Array, f: Array, t_mid: float, t_lo: float, t_hi: float, lam: Array):
    """:func:`rcdpr_env.core.tension.dual_newton` with ``reg = 0`` and scalar bounds.

    Returns ``(t, λ, converged, iterations)``.
    """
    n, m = A.shape
    max_iter, tol = DUAL_MAX_ITER, DUAL_TOL
    fmax = 0.0
    for i in range(n):
        fmax = max(fmax, abs(f[i]))
    rowmax = 0.0
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += abs(A[i, j])
        rowmax = max(rowmax, s)
    scale = 1.0 + fmax + rowmax * t_hi
    threshold = tol * scale
    lam = lam.copy()
    z, t, grad, value = _dual_evaluate(A, f, t_mid, t_lo, t_hi, lam)
    eye = np.eye(n)
    floor = 1e-10 * (1.0 + np.sum(A * A))
    for it in range(max_iter):
        if np.abs(grad).max() <= threshold:
            return t, lam, True, it
        H = np.zeros((n, n))
        for j in range(m):
            if z[j] > t_lo and z[j] < t_hi:
                for a in range(n):
                    for b in range(n):
                        H[a, b] += A[a, j] * A[b, j]
        exact = np.linalg.eigvalsh(H)[0] >= floor
        if not exact:
            H += floor * eye
        step = np.linalg.solve(H, grad)
        slope = np.dot(step, grad)
        s = 1.0
        while True:
            lam_new = lam + s * step
            z_new, t_new, grad_new, value_new = _dual_evaluate(A, f, t_mid, t_lo, t_hi, lam_new)
            if value_new >= value + 1e-4 * s * slope:
                break
            if s == 1.0 and exact:  # one quadratic piece along the step (numpy: same test)
                same = True
                for j in range(m):
                    if (z_new[j] <= t_lo) != (z[j] <= t_lo) or (z_new[j] >= t_hi) != (z[j] >= t_hi):
                        same = False
                        break
                if same:
                    break
            s *= 0.5
            if s < 1e-30:
                break
        lam, z, t, grad, value = lam_new, z_new, t_new, grad_new, value_new
        if not np.isfinite(value) or np.abs(lam).max() > 1e12:
            break
    return t, lam, bool(np.abs(grad).max() <= STALL_ACCEPT * threshold), max_iter


@numba.njit(cache=True)
def box_qp(H: Array, q: Array, t_lo: float, t_hi: float, t0: Array):
    """:func:`rcdpr_env.core.tension.box_qp` with scalar bounds: ``(t, iterations)``."""
    m = q.shape[0]
    t = np.empty(m)
    at_lo = np.zeros(m, dtype=np.bool_)
    at_hi = np.zeros(m, dtype=np.bool_)
    for j in range(m):
        t[j] = min(max(t0[j], t_lo), t_hi)
        at_lo[j] = t[j] <= t_lo
        at_hi[j] = t[j] >= t_hi
    for it in range(BOX_MAX_ITER):
        free = ~(at_lo | at_hi)
        target = t.copy()
        fi = np.nonzero(free)[0]
        bi = np.nonzero(~free)[0]
        nf = fi.shape[0]
        if nf > 0:
            Hff = np.empty((nf, nf))
            rhs = np.empty(nf)
            for a in range(nf):
                s = 0.0
                for c in range(bi.shape[0]):
                    s += H[fi[a], bi[c]] * t[bi[c]]
                rhs[a] = -q[fi[a]] - s
                for b in range(nf):
                    Hff[a, b] = H[fi[a], fi[b]]
            sol = np.linalg.solve(Hff, rhs)
            for a in range(nf):
                target[fi[a]] = sol[a]
        step = target - t
        below = free & (target < t_lo)
        above = free & (target > t_hi)
        if not (below.any() or above.any()):
            t = target
            g = _matvec(H, t) + q
            gmax = np.abs(g).max()
            k = 0
            wk = -np.inf
            for j in range(m):
                w = (-g[j] if at_lo[j] else 0.0) + (g[j] if at_hi[j] else 0.0)
                if w > wk:
                    wk, k = w, j
            if wk <= 1e-12 * (1.0 + gmax):
                return t, it + 1
            at_lo[k] = False
            at_hi[k] = False
            continue
        k = 0
        rk = np.inf
        for j in range(m):
            if below[j]:
                r = (t_lo - t[j]) / step[j]
            elif above[j]:
                r = (t_hi - t[j]) / step[j]
            else:
                r = np.inf
            if r < rk:
                rk, k = r, j
        t = t + rk * step
        if below[k]:
            t[k] = t_lo
            at_lo[k] = True
        else:
            t[k] = t_hi
            at_hi[k] = True
    raise RuntimeError("box QP active-set method did not terminate")


@numba.njit(cache=True)
def solve_tensions(
    A: Array,
    f: Array,
    t_min: float,
    t_max: float,
    relax_weight: float,
    lam0: Array,
    t_relax0: Array,
):
    """``DualNewtonTensionSolver.solve`` plus the λ = 0 pseudo-inverse tensions.

    Returns ``(t, feasible, rank_deficient, iterations, lam, t_relaxed, t_no_td)``; ``lam``
    and ``t_relaxed`` are the warm starts for the next call (unchanged where unused).
    ``t`` is clipped to the bounds like ``_BoundedProblem._result``.
    """
    n, m = A.shape
    t_mid = 0.5 * (t_min + t_max)
    U, sv, Vt = np.linalg.svd(A, full_matrices=False)
    smax = 0.0
    for i in range(sv.shape[0]):
        smax = max(smax, sv[i])
    rank = 0
    for i in range(sv.shape[0]):
        if sv[i] > RANK_TOL * max(smax, 1e-300):
            rank += 1
    # np.linalg.pinv(A) @ f: cutoff rcond = 1e-15 relative to the largest singular value.
    cutoff = 1e-15 * smax
    pinv = np.zeros((m, n))
    for k in range(sv.shape[0]):
        if sv[k] > cutoff:
            inv = 1.0 / sv[k]
            for j in range(m):
                for i in range(n):
                    pinv[j, i] += Vt[k, j] * inv * U[i, k]
    t_no_td = _matvec(pinv, f)
    rank_deficient = rank < n
    lam = lam0.copy()
    t_relaxed = t_relax0.copy()
    if not rank_deficient:
        t, lam_new, ok, iters = dual_newton(A, f, t_mid, t_min, t_max, lam0)
        if not ok and np.any(lam0 != 0.0):
            t, lam_new, ok, cold = dual_newton(A, f, t_mid, t_min, t_max, np.zeros(n))
            iters += cold
        if ok:
            return (
                np.minimum(np.maximum(t, t_min), t_max),
                True,
                False,
                iters,
                lam_new,
                t_relaxed,
                t_no_td,
            )
    AtA = _matmul(A.T.copy(), A)
    H = np.eye(m) + relax_weight * AtA
    q = -t_mid - relax_weight * _rmatvec(A, f)
    t, iters = box_qp(H, q, t_min, t_max, t_relax0)
    t_relaxed = t.copy()
    return (
        np.minimum(np.maximum(t, t_min), t_max),
        False,
        rank_deficient,
        iters,
        lam,
        t_relaxed,
        t_no_td,
    )


# ----------------------------------------------------------------------------- the tick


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
        A, f, scalars[S_T_MIN], scalars[S_T_MAX], scalars[S_RELAX_WEIGHT], lam0, t_relax0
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


# ----------------------------------------------------------------------------- state and batch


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
def read_state(qpos: Array, qvel: Array, payload_qv: Array, drone_q: Array, drone_v: Array):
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


@numba.njit(cache=True)
def tick_from_state(
    qpos: Array,
    qvel: Array,
    payload_qv: Array,
    drone_q: Array,
    drone_v: Array,
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    omega_n: Array,
    omega_n_dot: Array,
    n_ref: Array,
    dt: float,
    design: tuple[Array, ...],  # attach_local … scalars, as control_tick takes them
    lam0: Array,
    t_relax0: Array,
):
    """:func:`read_state`, :func:`control_tick` and :func:`rotate_directions` in one call.

    Returns the 7 state arrays of :func:`read_state`, the 18 outputs of
    :func:`control_tick`, then ``n_ref`` and ``ṅ_ref`` for the next tick (27 items).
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
    payload_qv: Array,
    drone_q: Array,
    drone_v: Array,
    ref_pos: Array,
    ref_rot: Array,
    ref_vel: Array,
    ref_acc: Array,
    omega_n: Array,
    omega_n_dot: Array,
    n_ref: Array,
    dt: float,
    design: tuple[Array, ...],  # attach_local … scalars, as control_tick takes them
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

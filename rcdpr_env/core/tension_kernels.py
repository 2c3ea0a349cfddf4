"""Compiled mirrors (numba) of :mod:`rcdpr_env.core.tension` and the small linear algebra
they share with the control kernels.

:func:`solve_tensions` does what :class:`~rcdpr_env.core.tension.DualNewtonTensionSolver`
does: the exact dual semismooth Newton (:func:`dual_newton`, warm start, cold retry), the
relaxed problem by the primal active-set :func:`box_qp`, and the λ = 0 pseudo-inverse
tensions, with the reference's iteration limits and tolerances (imported from it), so the
two agree to round-off (``tests/core/test_fast_tick.py``). Compiled with ``cache=True``.
"""

from __future__ import annotations

import numba
import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.core.tension import BOX_MAX_ITER, DUAL_MAX_ITER, DUAL_TOL, RANK_TOL, STALL_ACCEPT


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


@numba.njit(cache=True)
def _dual_evaluate(A: Array, f: Array, t_mid: Array, t_lo: Array, t_hi: Array, lam: Array):
    m = A.shape[1]
    z = _rmatvec(A, lam)
    t = np.empty(m)
    dd = 0.0
    for j in range(m):
        z[j] += t_mid[j]
        t[j] = min(max(z[j], t_lo[j]), t_hi[j])
        d = t[j] - t_mid[j]
        dd += d * d
    r = _matvec(A, t) - f  # A t − f
    grad = -r
    value = 0.5 * dd - np.dot(lam, r)
    return z, t, grad, value


@numba.njit(cache=True)
def dual_newton(A: Array, f: Array, t_mid: Array, t_lo: Array, t_hi: Array, lam: Array):
    """:func:`rcdpr_env.core.tension.dual_newton` with ``reg = 0`` (bounds per cable).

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
    scale = 1.0 + fmax + rowmax * t_hi.max()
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
            if z[j] > t_lo[j] and z[j] < t_hi[j]:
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
                    lo, hi = t_lo[j], t_hi[j]
                    if (z_new[j] <= lo) != (z[j] <= lo) or (z_new[j] >= hi) != (z[j] >= hi):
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
def box_qp(H: Array, q: Array, t_lo: Array, t_hi: Array, t0: Array):
    """:func:`rcdpr_env.core.tension.box_qp` (bounds per cable): ``(t, iterations)``."""
    m = q.shape[0]
    t = np.empty(m)
    at_lo = np.zeros(m, dtype=np.bool_)
    at_hi = np.zeros(m, dtype=np.bool_)
    for j in range(m):
        t[j] = min(max(t0[j], t_lo[j]), t_hi[j])
        at_lo[j] = t[j] <= t_lo[j]
        at_hi[j] = t[j] >= t_hi[j]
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
                r = (t_lo[j] - t[j]) / step[j]
            elif above[j]:
                r = (t_hi[j] - t[j]) / step[j]
            else:
                r = np.inf
            if r < rk:
                rk, k = r, j
        t = t + rk * step
        if below[k]:
            t[k] = t_lo[k]
            at_lo[k] = True
        else:
            t[k] = t_hi[k]
            at_hi[k] = True
    raise RuntimeError("box QP active-set method did not terminate")


@numba.njit(cache=True)
def solve_tensions(
    A: Array,
    f: Array,
    t_min: Array,
    t_max: Array,
    relax_weight: float,
    lam0: Array,
    t_relax0: Array,
):
    """``DualNewtonTensionSolver.solve`` plus the λ = 0 pseudo-inverse tensions.

    Returns ``(t, feasible, rank_deficient, iterations, lam, t_relaxed, t_no_td)``; ``lam``
    and ``t_relaxed`` are the warm starts for the next call (unchanged where unused).
    ``t`` is clipped to the bounds like ``BoundedProblem.result``; ``t_min`` and ``t_max``
    are each cable's bounds.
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

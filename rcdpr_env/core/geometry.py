"""Rotation and vector helpers shared by the maths core.

All functions are pure numpy, except :func:`segment_distances` (numba: the envs call it
every step). Vectorised functions accept a leading batch axis (``(..., 3)``) so the
kinematics can treat the m cables without Python loops.
Quaternions are ``(w, x, y, z)``, the MuJoCo convention.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

E3 = np.array([0.0, 0.0, 1.0])


def skew(v: Array) -> Array:
    """Return ``[v]x`` so that ``skew(v) @ u == cross(v, u)``; batched over leading axes."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(S: Array) -> Array:
    """Inverse of :func:`skew` applied to the skew-symmetric part of ``S``."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


def cross(a: Array, b: Array) -> Array:
    """Cross product over the last axis, written out (``np.cross`` is slow on tiny arrays)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def normalize(v: Array) -> Array:
    """Unit vectors along the last axis."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def exp_so3(phi: Array) -> Array:
    """Rotation matrix ``exp([phi]x)`` (Rodrigues), batched; exact near ``phi = 0``."""
    phi = np.asarray(phi, dtype=float)
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = skew(phi)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def log_so3(R: Array) -> Array:
    """Rotation vector ``phi`` with ``exp_so3(phi) == R`` and ``|phi| <= pi``."""
    R = np.asarray(R, dtype=float)
    axis_part = vee(R)  # = sin(theta) * axis
    sin_theta = float(np.linalg.norm(axis_part))
    # atan2 keeps full precision near 0 and pi, where arccos of the trace loses half the digits.
    theta = float(np.arctan2(sin_theta, (np.trace(R) - 1.0) / 2.0))
    if theta < 1e-8:
        return axis_part
    if np.pi - theta < 1e-3:
        # Near pi the skew part is tiny; take the axis from the symmetric part instead.
        # R = cos θ I + sin θ [a]x + (1 − cos θ) a aᵀ: the symmetric part gives a aᵀ.
        B = ((R + R.T) / 2.0 - np.cos(theta) * np.eye(3)) / (1.0 - np.cos(theta))
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / np.sqrt(B[k, k])
        if axis @ axis_part < 0:
            axis = -axis
        return theta * axis
    return theta / sin_theta * axis_part


def rotation_error(R_desired: Array, R: Array) -> Array:
    """World-frame rotation error ``log(R_d Rᵀ)``: rotating R by it gives R_d.

    Used in place of the paper's roll-pitch-yaw difference in eq. (23), whose
    velocity counterpart is ω (see docs/model.md §1).
    """
    return log_so3(R_desired @ R.T)


def quat_to_rotation(q: Array, renormalize: bool = True) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` ordered ``(w, x, y, z)``,
    made unit first unless ``renormalize=False`` (MuJoCo's are unit already: the simulator
    reads them as they are, as the compiled tick does)."""
    q = np.asarray(q, dtype=float)
    if renormalize:
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_to_quat(R: Array) -> Array:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix (Shepperd)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
        )
    else:
        k = int(np.argmax(np.diag(R)))
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[k, k] - R[i, i] - R[j, j])
        q = np.empty(4)
        q[0] = (R[j, i] - R[i, j]) / s
        q[1 + k] = 0.25 * s
        q[1 + i] = (R[i, k] + R[k, i]) / s
        q[1 + j] = (R[j, k] + R[k, j]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rotation_from_rpy(rpy: Array) -> Array:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` from roll-pitch-yaw angles (the paper's ν)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def tangent_basis(n: Array) -> tuple[Array, Array]:
    """Orthonormal basis ``(u, v)`` of the plane ⊥ each unit ``n`` (shape ``(..., 3)``).

    ``u`` is the azimuth direction ``normalize(e3 × n)`` (horizontal: moving along it
    turns the cable counter-clockwise about the vertical) and ``v = u × n`` the
    elevation direction (moving along it tilts the cable away from vertical). When
    ``n`` is within 1e-6 of vertical the azimuth is undefined and ``u`` falls back to
    the world y axis projected on the plane (a jump in u, but always well defined).
    """
    n = np.asarray(n, dtype=float)
    u = cross(np.broadcast_to(E3, n.shape), n)
    norm_u = np.linalg.norm(u, axis=-1, keepdims=True)
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), n.shape)
    fallback = ey - np.sum(ey * n, axis=-1, keepdims=True) * n
    u = np.where(norm_u > 1e-6, u, fallback)
    u = normalize(u)
    v = cross(u, n)
    return u, v


@numba.njit(cache=True, error_model="numpy")
def segment_distances(start: Array, end: Array) -> Array:
    """Pairwise minimum distances ``(k, k)`` between segments ``start[i] → end[i]``.

    Closed form of the closest points with both parameters clamped to [0, 1]
    (Lumelsky 1985); the diagonal is +inf. Compiled: the envs call it every step.
    """
    k = start.shape[0]
    dist = np.full((k, k), np.inf)
    for i in range(k):
        for j in range(i + 1, k):
            d1 = end[i] - start[i]
            d2 = end[j] - start[j]
            r = start[i] - start[j]
            a, e = np.dot(d1, d1), np.dot(d2, d2)
            f, c, b = np.dot(d2, r), np.dot(d1, r), np.dot(d1, d2)
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 else 0.0
            t = (b * s + f) / e
            if t < 0.0 or t > 1.0:  # clamp t and recompute s for that end point
                t = min(max(t, 0.0), 1.0)
                s = min(max((t * b - c) / a, 0.0), 1.0)
            gap = r + s * d1 - t * d2
            dist[i, j] = dist[j, i] = np.sqrt(np.dot(gap, gap))
    return dist

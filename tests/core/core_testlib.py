"""Hypothesis strategies and independent oracles shared by the maths-core tests.

Nothing here calls ``rcdpr_env``: every oracle is written from the textbook formulas
(np.cross, explicit loops, scipy) so that a test comparing the core against it is a
real cross-check, not the same computation done twice.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import lsq_linear, minimize
from scipy.spatial.transform import Rotation

GRAVITY = 9.81
E3 = np.array([0.0, 0.0, 1.0])

# Moderate example counts keep the whole core suite well under a minute; set
# RCDPR_CORE_EXAMPLES (e.g. 2000) for a soak run.
_EXAMPLES = int(os.environ.get("RCDPR_CORE_EXAMPLES", "50"))
HYP = settings(deadline=None, max_examples=_EXAMPLES)
HYP_FEW = settings(deadline=None, max_examples=max(1, _EXAMPLES // 2))
# The solvers have rare (~1 in 40 000 well-posed problems) convergence failures that are
# pinned by deterministic xfail tests; like every property here, the tension properties
# run on the suite's derandomised example sequence (tests/conftest.py), and the
# "explore" profile with RCDPR_CORE_EXAMPLES set is the soak run that looks for more.
# Some tension strategies reject most draws (e.g. "a bound must be active"): that is by
# design, so the filtering health check is off for them.
_FILTERED = [HealthCheck.filter_too_much]
HYP_TENSION = settings(HYP, suppress_health_check=_FILTERED)
HYP_TENSION_FEW = settings(HYP_FEW, suppress_health_check=_FILTERED)


# --------------------------------------------------------------------- strategies
def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vectors(shape, scale: float = 1.0) -> st.SearchStrategy[np.ndarray]:
    """Arrays of the given shape with entries in ``[-scale, scale]``."""
    return hnp.arrays(np.float64, shape, elements=finite(-scale, scale))


@st.composite
def rotations(draw) -> np.ndarray:
    """Uniform-ish random rotation matrices from a (non-degenerate) random quaternion."""
    q = draw(vectors(4).filter(lambda q: np.linalg.norm(q) > 0.2))
    return Rotation.from_quat(q).as_matrix()


def spherical(polar: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 3) from polar angle (from +z) and azimuth."""
    return np.stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)],
        axis=-1,
    )


@st.composite
def up_directions(draw, m: int, min_polar: float = 0.05, max_polar: float = 1.4):
    """m random unit cable directions with positive z (polar angle below ~80°)."""
    polar = draw(hnp.arrays(np.float64, m, elements=finite(min_polar, max_polar)))
    azimuth = draw(hnp.arrays(np.float64, m, elements=finite(-np.pi, np.pi)))
    return spherical(polar, azimuth)


@dataclass(frozen=True)
class Config:
    """A random instantaneous state of payload + m cables (all world frame except b_L)."""

    m: int
    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray  # (ṗ, ω)
    accel: np.ndarray  # (p̈, ω̇)
    attach_local: np.ndarray  # (m, 3)
    lengths: np.ndarray  # (m,)
    n: np.ndarray  # (m, 3) unit, z > 0
    omega_n: np.ndarray  # (m, 3)
    omega_n_dot: np.ndarray  # (m, 3)

    @property
    def b(self) -> np.ndarray:
        return self.attach_local @ self.rotation.T

    @property
    def omega(self) -> np.ndarray:
        return self.twist[3:]


@st.composite
def configurations(draw, min_m: int = 3, max_m: int = 16) -> Config:
    m = draw(st.integers(min_m, max_m))
    return Config(
        m=m,
        position=draw(vectors(3, 2.0)),
        rotation=draw(rotations()),
        twist=draw(vectors(6, 2.0)),
        accel=draw(vectors(6, 3.0)),
        attach_local=draw(vectors((m, 3), 0.5)),
        lengths=draw(hnp.arrays(np.float64, m, elements=finite(0.3, 2.0))),
        n=draw(up_directions(m)),
        omega_n=draw(vectors((m, 3), 2.0)),
        omega_n_dot=draw(vectors((m, 3), 2.0)),
    )


@dataclass(frozen=True)
class Body:
    """Rigid-body parameters: inertia about the COM in body axes, COM in body frame."""

    mass: float
    com_local: np.ndarray
    inertia_com: np.ndarray


@st.composite
def bodies(draw, max_offset: float = 0.3) -> Body:
    """A physically valid body: a solid box (so the principal moments satisfy the
    triangle inequality, as MuJoCo requires) with random axes and an off-origin COM."""
    mass = draw(finite(0.2, 5.0))
    dims = draw(hnp.arrays(np.float64, 3, elements=finite(0.05, 0.6)))
    principal = (
        mass
        / 12.0
        * np.array(
            [dims[1] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[1] ** 2]
        )
    )
    Rp = draw(rotations())
    inertia = Rp @ np.diag(principal) @ Rp.T
    inertia = 0.5 * (inertia + inertia.T)
    return Body(mass, draw(vectors(3, max_offset)), inertia)


# --------------------------------------------------------------------- small oracles
def rotvec_matrix(phi: np.ndarray) -> np.ndarray:
    """exp([phi]x) by scipy (independent of rcdpr_env.core.geometry)."""
    return Rotation.from_rotvec(phi).as_matrix()


def skew_oracle(v: np.ndarray) -> np.ndarray:
    """[v]x built column by column from np.cross with the unit vectors."""
    return np.stack([np.cross(v, e) for e in np.eye(3)], axis=1)


def block_N(n: np.ndarray) -> np.ndarray:
    """The paper's N (3m×m), eq. (3), by an explicit loop."""
    m = n.shape[0]
    N = np.zeros((3 * m, m))
    for i in range(m):
        N[3 * i : 3 * i + 3, i] = n[i]
    return N


def J_xi_oracle(b: np.ndarray) -> np.ndarray:
    """Stacked [I, −[b_i]x] blocks (3m×6) so that ξ̇ = J_ξ ẋ."""
    return np.vstack([np.hstack([np.eye(3), -skew_oracle(bi)]) for bi in b])


def newton_euler_acceleration(
    body: Body, R: np.ndarray, omega: np.ndarray, wrench_O: np.ndarray, g: float = GRAVITY
) -> np.ndarray:
    """(p̈_O, ω̇) from Newton–Euler about the centre of mass, for a wrench about O_L.

    m a_c = F + m g;  J_w ω̇ + ω × J_w ω = τ_c = τ_O − c × F;
    p̈_O = a_c − ω̇ × c − ω × (ω × c).
    """
    c = R @ body.com_local
    J_w = R @ body.inertia_com @ R.T
    F, tau_O = wrench_O[:3], wrench_O[3:]
    a_c = F / body.mass - g * E3
    tau_c = tau_O - np.cross(c, F)
    omega_dot = np.linalg.solve(J_w, tau_c - np.cross(omega, J_w @ omega))
    p_ddot = a_c - np.cross(omega_dot, c) - np.cross(omega, np.cross(omega, c))
    return np.concatenate([p_ddot, omega_dot])


def inverse_dynamics_wrench(
    body: Body, R: np.ndarray, omega: np.ndarray, accel: np.ndarray, g: float = GRAVITY
) -> np.ndarray:
    """The applied wrench about O_L that produces ``accel = (p̈_O, ω̇)`` (Newton–Euler)."""
    c = R @ body.com_local
    J_w = R @ body.inertia_com @ R.T
    p_ddot, omega_dot = accel[:3], accel[3:]
    a_c = p_ddot + np.cross(omega_dot, c) + np.cross(omega, np.cross(omega, c))
    F = body.mass * (a_c + g * E3)
    tau_c = J_w @ omega_dot + np.cross(omega, J_w @ omega)
    return np.concatenate([F, tau_c + np.cross(c, F)])


def fd5(fun, t: float, h: float):
    """Fourth-order central difference f'(t) ≈ [f(t−2h) − 8f(t−h) + 8f(t+h) − f(t+2h)]/(12h).

    Truncation error h⁴/30·|f⁽⁵⁾|; round-off about 1.5·eps·|f|/h.
    """
    return (fun(t - 2 * h) - 8 * fun(t - h) + 8 * fun(t + h) - fun(t + 2 * h)) / (12 * h)


# --------------------------------------------------------------------- tension problems
def wrench_map(rng: np.random.Generator, m: int, n_task: int) -> np.ndarray:
    """A = S J_Rᵀ for a random geometry: cables 6°–70° from vertical, attachments in a
    1 m cube, S a random selection of ``n_task`` of the 6 wrench components."""
    n = spherical(rng.uniform(0.1, 1.2, m), rng.uniform(-np.pi, np.pi, m))
    b = rng.uniform(-0.5, 0.5, (m, 3))
    JRt = np.vstack([n.T, np.cross(b, n).T])  # 6×m, column i = [n_i; b_i × n_i]
    rows = np.sort(rng.choice(6, n_task, replace=False))
    return JRt[rows]


def interior_tensions(rng: np.random.Generator, m: int, t_min: float, t_max: float) -> np.ndarray:
    """A strictly feasible t_true, 2 %–100 % of the range away from the bounds; about
    two thirds of the entries lie close to a bound so that the optimum often has
    active bounds, while the feasible set keeps a non-empty interior (well posed)."""
    span = t_max - t_min
    u = rng.uniform(0.02, 0.15, m) * span
    near = np.where(rng.random(m) < 0.5, t_min + u, t_max - u)
    anywhere = rng.uniform(t_min + 0.02 * span, t_max - 0.02 * span, m)
    return np.where(rng.random(m) < 2 / 3, near, anywhere)


def infeasible_wrench(rng: np.random.Generator, A: np.ndarray, t_min: float, t_max: float):
    """A wrench f with a certificate of infeasibility: for a random y,
    yᵀf exceeds max over the box of yᵀA t by a margin, so no bounded t has A t = f."""
    y = rng.normal(size=A.shape[0])
    g = A.T @ y
    best = float(np.sum(np.maximum(g * t_min, g * t_max)))
    f = A @ rng.uniform(t_min, t_max, A.shape[1])
    margin = rng.uniform(0.5, 20.0)
    return f + (best - y @ f + margin) * y / (y @ y)


@dataclass(frozen=True)
class TensionProblem:
    A: np.ndarray
    f: np.ndarray
    t_min: float
    t_max: float
    t_true: np.ndarray | None

    @property
    def m(self) -> int:
        return self.A.shape[1]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def t_mid(self) -> np.ndarray:
        return np.full(self.m, 0.5 * (self.t_min + self.t_max))


@st.composite
def tension_problems(
    draw, kind: str = "feasible", min_m: int = 3, max_m: int = 16, min_redundancy: int = 1
) -> TensionProblem:
    """Random tension-distribution problems. Hypothesis picks the sizes, the bounds and
    a seed; numpy draws the geometry from the seed, so the matrices are generic (no
    hypothesis-style repeated or zero entries that would make degenerate problems).

    kind: ``"feasible"`` (f = A t_true, t_true strictly inside the box), ``"interior"``
    (t_true near t_m, so no bound is active at the optimum) or ``"infeasible"``.
    """
    m = draw(st.integers(min_m, max_m))
    n_task = draw(st.sampled_from([k for k in (2, 3, 6) if k <= m - min_redundancy]))
    t_min = draw(st.sampled_from([0.0, 0.1, 0.5]))
    t_max = t_min + draw(finite(1.0, 20.0))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    A = wrench_map(rng, m, n_task)
    t_mid = np.full(m, 0.5 * (t_min + t_max))
    if kind == "feasible":
        t_true = interior_tensions(rng, m, t_min, t_max)
    elif kind == "interior":
        d = rng.normal(size=m)
        t_true = t_mid + 0.45 * (t_max - t_min) * rng.uniform(0.0, 1.0) * d / np.linalg.norm(d)
    elif kind == "infeasible":
        return TensionProblem(A, infeasible_wrench(rng, A, t_min, t_max), t_min, t_max, None)
    else:  # pragma: no cover - programming error in a test
        raise ValueError(kind)
    return TensionProblem(A, A @ t_true, t_min, t_max, t_true)


def kkt_enumeration(A, f, t_min, t_max, tol=1e-9):
    """Exhaustive active-set oracle for min ½‖t − t_m‖², A t = f, t_min ≤ t ≤ t_max.

    For each assignment lower/upper/free of the m cables: fix the bound ones, solve the
    equality-constrained least-distance problem on the free set (t_F = t_mF + A_Fᵀλ),
    then check primal feasibility of the free tensions and the KKT sign conditions of
    the bound ones ((t_m + Aᵀλ)_i ≤ t_min at a lower bound, ≥ t_max at an upper).
    Returns every ``(t, lower_set, upper_set)`` that passes.
    """
    n, m = A.shape
    t_mid = np.full(m, 0.5 * (t_min + t_max))
    scale = t_max - t_min
    out = []
    for labels in itertools.product("LUF", repeat=m):
        lab = np.array(labels)
        free = lab == "F"
        if free.sum() < n:
            continue
        t = np.where(lab == "L", t_min, np.where(lab == "U", t_max, 0.0))
        A_F = A[:, free]
        if np.linalg.matrix_rank(A_F) < n:
            continue
        rhs = f - A[:, ~free] @ t[~free] - A_F @ t_mid[free]
        lam = np.linalg.solve(A_F @ A_F.T, rhs)
        z = t_mid + A.T @ lam
        t[free] = z[free]
        ok = (
            np.all(t[free] >= t_min - tol * scale)
            and np.all(t[free] <= t_max + tol * scale)
            and np.all(z[lab == "L"] <= t_min + tol * scale)
            and np.all(z[lab == "U"] >= t_max - tol * scale)
        )
        if ok:
            out.append((t, lab == "L", lab == "U"))
    return out


def slsqp_oracle(A, f, t_min, t_max):
    """scipy SLSQP on the bounded least-distance problem with tight tolerances."""
    m = A.shape[1]
    t_mid = np.full(m, 0.5 * (t_min + t_max))
    x0 = np.clip(np.linalg.pinv(A) @ f, t_min, t_max)
    res = minimize(
        lambda t: 0.5 * np.sum((t - t_mid) ** 2),
        x0,
        jac=lambda t: t - t_mid,
        method="SLSQP",
        bounds=[(t_min, t_max)] * m,
        constraints=[{"type": "eq", "fun": lambda t: A @ t - f, "jac": lambda t: A}],
        options={"ftol": 1e-13, "maxiter": 1000},
    )
    # SLSQP may stop with "positive directional derivative" once it cannot improve in
    # floating point; accept that only if the point is feasible to round-off.
    t = res.x
    assert res.success or (res.status == 8 and np.abs(A @ t - f).max() < 1e-9), res.message
    assert np.all(t >= t_min - 1e-12) and np.all(t <= t_max + 1e-12)
    return t


def relaxed_oracle(A, f, t_min, t_max, w=1e4):
    """Bounded linear least squares of the relaxed objective
    ½‖t − t_m‖² + (w/2)‖A t − f‖²: stack [I; √w A] t ≈ [t_m; √w f] (scipy BVLS)."""
    m = A.shape[1]
    t_mid = np.full(m, 0.5 * (t_min + t_max))
    M = np.vstack([np.eye(m), np.sqrt(w) * A])
    rhs = np.concatenate([t_mid, np.sqrt(w) * f])
    res = lsq_linear(M, rhs, bounds=(t_min, t_max), method="bvls", tol=1e-15)
    return res.x

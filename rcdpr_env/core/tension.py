"""Tension distribution (paper Sec. V-b, eqs. 24–26).

Problem, for the task-space wrench map ``A = S J_Rᵀ`` (n×m) and wrench ``f = S f_d``::

    minimise ½‖t − t_m‖²   subject to   A t = f,   t_min ≤ t ≤ t_max,

with ``t_m = (t_min + t_max)/2``. Without bounds its solution is eq. (26) with the
optimal λ; the paper's "without tension distribution" is λ = 0, the pseudo-inverse.

When the bounded problem is infeasible, or the geometry is rank deficient, every
solver here falls back to the *relaxed* problem::

    minimise ½‖t − t_m‖² + (w/2)‖A t − f‖²   subject to   t_min ≤ t ≤ t_max,

which always has a unique solution, keeps the tensions inside their bounds and
degrades tracking gracefully (docs/model.md §5.2: raw infeasible output wrecked tracking).

Two solvers give the same answer: :class:`OsqpTensionSolver` (the reference, set up
once and only ``update``-d and warm-started afterwards) and
:class:`DualNewtonTensionSolver`, an exact semismooth Newton method on the dual,
about 10× cheaper for the sizes here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, Protocol

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array

STALL_ACCEPT = 1e3
"""A dual Newton run that ends its iterations within this factor of its tolerance converged."""

RANK_TOL = 1e-6
"""Singular values below ``RANK_TOL × σ_max`` of ``A`` count as a lost wrench direction."""
DUAL_MAX_ITER = 40
"""Newton iterations of :func:`dual_newton` (it converges in a handful from a warm start)."""
DUAL_TOL = 1e-11
"""Gradient tolerance of :func:`dual_newton`, relative to the problem's scale."""
BOX_MAX_ITER = 200
"""Active-set iterations of :func:`box_qp` (at most one per bound change)."""


@dataclass(frozen=True)
class TensionResult:
    """Solution of one tension-distribution problem, with diagnostics.

    ``feasible`` is True when the bounded problem had a solution (the returned
    tensions then satisfy the wrench equality); otherwise ``method`` is
    ``"relaxed"`` and ``wrench_residual`` says how much of the wrench was missed.
    """

    tensions: Array
    feasible: bool
    rank_deficient: bool
    method: Literal["exact", "relaxed"]
    wrench_residual: float
    active_lower: NDArray[np.bool_]
    active_upper: NDArray[np.bool_]
    lower_margin: Array
    upper_margin: Array
    iterations: int

    @property
    def min_margin(self) -> float:
        """Smallest distance of any tension to either bound (N)."""
        return float(min(self.lower_margin.min(), self.upper_margin.min()))


def pseudo_inverse_tensions(A: Array, f: Array) -> Array:
    """The paper's λ = 0 solution ``(J_Rᵀ)† f_d`` of eq. (26); may be negative."""
    return np.linalg.pinv(A) @ f


def wrench_rank(A: Array) -> int:
    """Numerical rank of the wrench map, relative tolerance :data:`RANK_TOL`."""
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > RANK_TOL * max(s.max(initial=0.0), 1e-300)))


class TensionSolver(Protocol):
    """Anything that solves the bounded problem for a new ``(A, f)`` each call."""

    def solve(self, A: Array, f: Array) -> TensionResult: ...


class BoundedProblem:
    """The bounds and sizes of the tension distribution problem, and the assembly of its
    :class:`TensionResult`: shared by the concrete solvers and the compiled tick."""

    def __init__(
        self,
        num_cables: int,
        num_task_dofs: int,
        t_min: float,
        t_max: float,
        relax_weight: float = 1e4,
        bound_tol: float = 1e-7,
    ) -> None:
        if num_task_dofs > num_cables:
            raise ValueError(
                f"num_task_dofs = {num_task_dofs} must be <= num_cables = {num_cables}"
            )
        if not 0.0 <= t_min < t_max:
            raise ValueError(f"need 0 <= t_min < t_max, got t_min={t_min}, t_max={t_max}")
        if relax_weight <= 0:
            raise ValueError(f"relax_weight must be > 0, got {relax_weight}")
        self.m, self.n = num_cables, num_task_dofs
        self.t_min, self.t_max = float(t_min), float(t_max)
        self.t_lo = np.full(num_cables, self.t_min)
        self.t_hi = np.full(num_cables, self.t_max)
        self.t_mid = np.full(num_cables, 0.5 * (self.t_min + self.t_max))
        self.relax_weight = float(relax_weight)
        self.bound_tol = bound_tol * self.t_max
        self._init_solver()

    def _init_solver(self) -> None:
        """A concrete solver's own state, set up once the bounds are (none here)."""

    def set_upper_bounds(self, t_hi: Array) -> None:
        """Each cable's upper bound from now on (a weakened drone carries less); every
        cable's target ``t_m`` stays the middle of its own range."""
        t_hi = np.asarray(t_hi, dtype=float)
        if (
            t_hi.shape != (self.m,)
            or not np.all(t_hi > self.t_lo)
            or not np.all(t_hi <= self.t_max)
        ):
            raise ValueError(
                f"upper bounds must be {self.m} values in ({self.t_min:g}, {self.t_max:g}], "
                f"got {t_hi}"
            )
        self.t_hi = t_hi.copy()
        self.t_mid = 0.5 * (self.t_lo + self.t_hi)
        self._bounds_changed()

    def _bounds_changed(self) -> None:
        """Follow new bounds in a concrete solver's own state (nothing here)."""

    def _check(self, A: Array, f: Array) -> None:
        if A.shape != (self.n, self.m) or f.shape != (self.n,):
            raise ValueError(
                f"expected A of shape {(self.n, self.m)} and f of shape {(self.n,)}, "
                f"got {A.shape} and {f.shape}"
            )

    def _exact_dual_newton(self, A: Array, f: Array, lam0: Array) -> tuple[Array, Array, bool, int]:
        """:func:`dual_newton` from ``lam0``; a stalled warm start is retried cold."""
        t, lam, ok, iters = dual_newton(A, f, self.t_mid, self.t_lo, self.t_hi, lam0, reg=0.0)
        if not ok and np.any(lam0 != 0.0):  # a stale warm start can stall; a cold start decides
            t, lam, ok, cold = dual_newton(
                A, f, self.t_mid, self.t_lo, self.t_hi, np.zeros(self.n), reg=0.0
            )
            iters += cold
        return t, lam, ok, iters

    def _relaxed_box_qp(self, A: Array, f: Array, t0: Array) -> tuple[Array, int]:
        """The relaxed problem as a box QP with Hessian ``I + w AᵀA``, solved exactly."""
        w = self.relax_weight
        H = np.eye(self.m) + w * (A.T @ A)
        q = -self.t_mid - w * (A.T @ f)
        return box_qp(H, q, self.t_lo, self.t_hi, t0)

    def result(
        self, A: Array, f: Array, t: Array, feasible: bool, rank_deficient: bool, iterations: int
    ) -> TensionResult:
        """A solution ``t`` (clipped to the bounds) as a :class:`TensionResult`, with its
        residual, active bounds and margins: how every solver reports, the compiled
        tick's included."""
        t = np.clip(t, self.t_lo, self.t_hi)
        lower = t - self.t_lo
        upper = self.t_hi - t
        return TensionResult(
            tensions=t,
            feasible=feasible,
            rank_deficient=rank_deficient,
            method="exact" if feasible else "relaxed",
            wrench_residual=float(np.linalg.norm(A @ t - f)),
            active_lower=lower <= self.bound_tol,
            active_upper=upper <= self.bound_tol,
            lower_margin=lower,
            upper_margin=upper,
            iterations=iterations,
        )


class OsqpTensionSolver(BoundedProblem):
    """Reference solver: OSQP, set up once, then ``update`` + warm start every call.

    Two OSQP workspaces are built at construction with fixed sparsity patterns:
    the exact problem (variables t; rows ``A t = f`` and the box) and the relaxed
    one (variables ``(t, s)``; ``A t − s = f``, cost ``½‖t − t_m‖² + (w/2)‖s‖²``).
    Polishing gives active-set accuracy (about 1e-10 N). The rho adaptation runs at a
    fixed iteration interval, not OSQP's timing-based default, so results are
    deterministic.

    OSQP decides feasibility only when it says SOLVED or PRIMAL_INFEASIBLE; a SOLVED
    answer whose wrench residual (within the bounds) exceeds 1e-9·(1 + ‖f‖) is refined
    by dual Newton from OSQP's multipliers (polishing fails at degenerate optima). Any
    other status (iteration limit, inaccurate) is not a verdict: the exact problem is then
    settled by :func:`dual_newton`, and the relaxed one by :func:`box_qp`.
    """

    _SETTINGS: ClassVar[dict[str, object]] = {
        "verbose": False,
        "eps_abs": 1e-7,
        "eps_rel": 1e-7,
        "polishing": True,
        "max_iter": 50000,
        "warm_starting": True,
        # OSQP's default (0) times its setup to pick when rho adapts: results would then
        # depend on the machine's load. A fixed interval keeps every solve deterministic.
        "adaptive_rho_interval": 25,
    }

    def _init_solver(self) -> None:
        # Last (x, y) of each workspace: what a rebuilt copy warm-starts from.
        self._last: dict[str, tuple[Array, Array]] = {}
        self._setup_workspaces()

    def _setup_workspaces(self) -> None:
        m, n = self.m, self.n
        # Exact: columns j hold rows [0..n-1] (A[:, j]) and row n + j (identity).
        rows = np.concatenate([np.r_[np.arange(n), n + j] for j in range(m)])
        indptr = np.arange(0, (n + 1) * (m + 1), n + 1)
        ones = np.ones((n + 1) * m)
        A0 = sp.csc_matrix((ones, rows, indptr), shape=(n + m, m))
        self._exact = osqp.OSQP()
        self._exact.setup(
            P=sp.identity(m, format="csc"),
            q=-self.t_mid,
            A=A0,
            l=np.r_[np.zeros(n), self.t_lo],
            u=np.r_[np.zeros(n), self.t_hi],
            **self._SETTINGS,
        )
        # Relaxed: t columns as above; slack column k holds -1 in row k.
        rows_r = np.concatenate([rows, np.arange(n)])
        indptr_r = np.r_[indptr, indptr[-1] + 1 + np.arange(n)]
        A0_r = sp.csc_matrix((np.r_[ones, -np.ones(n)], rows_r, indptr_r), shape=(n + m, m + n))
        P_r = sp.diags(np.r_[np.ones(m), np.full(n, self.relax_weight)], format="csc")
        self._relaxed = osqp.OSQP()
        self._relaxed.setup(
            P=P_r,
            q=np.r_[-self.t_mid, np.zeros(n)],
            A=A0_r,
            l=np.r_[np.zeros(n), self.t_lo],
            u=np.r_[np.zeros(n), self.t_hi],
            **self._SETTINGS,
        )
        for name, (x, y) in self._last.items():
            getattr(self, name).warm_start(x=x, y=y)

    def _bounds_changed(self) -> None:
        n = self.n
        self._exact.update(q=-self.t_mid)
        self._relaxed.update(q=np.r_[-self.t_mid, np.zeros(n)])

    def __getstate__(self) -> dict[str, object]:
        """Everything but the OSQP workspaces (C objects that cannot be pickled)."""
        return {k: v for k, v in self.__dict__.items() if k not in ("_exact", "_relaxed")}

    def __setstate__(self, state: dict[str, object]) -> None:
        """Rebuild the workspaces and warm-start them where the original left off.

        OSQP's adapted step size and its other iterates are not restored, so a copy's
        later solves agree with the original's to about 1e-12 N, not bit for bit (the
        compiled backend does not use OSQP on the hot path and copies exactly).
        """
        self.__dict__.update(state)
        self._setup_workspaces()

    @staticmethod
    def _residual_tol(f: Array) -> float:
        """Largest accepted ``|A t − f|`` entry of an exact solution (N, N·m)."""
        return 1e-9 * (1.0 + float(np.abs(f).max(initial=0.0)))

    def _a_values(self, A: Array) -> Array:
        return np.vstack([A, np.ones((1, self.m))]).T.ravel()

    def solve(self, A: Array, f: Array) -> TensionResult:
        """Solve for one ``(A, f)``; falls back to the relaxed problem when infeasible."""
        self._check(A, f)
        ax = self._a_values(A)
        rank_deficient = wrench_rank(A) < self.n
        if not rank_deficient:
            self._exact.update(Ax=ax, l=np.r_[f, self.t_lo], u=np.r_[f, self.t_hi])
            res = self._exact.solve(raise_error=False)
            self._last["_exact"] = (res.x, res.y)
            status = res.info.status_val
            if status == osqp.SolverStatus.OSQP_SOLVED:
                t, iters = np.clip(res.x, self.t_lo, self.t_hi), res.info.iter
                if np.abs(A @ t - f).max() > self._residual_tol(f):
                    # Solved but to OSQP's tolerance only (polishing fails where LICQ
                    # does): refine with dual Newton from OSQP's multipliers (λ = −y).
                    refined, _, ok, more = self._exact_dual_newton(A, f, -res.y[: self.n])
                    if ok:
                        t, iters = refined, iters + more
                return self.result(A, f, t, True, False, iters)
            if status != osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE:
                t, _, ok, iters = self._exact_dual_newton(A, f, np.zeros(self.n))
                if ok:
                    return self.result(A, f, t, True, False, res.info.iter + iters)
        self._relaxed.update(
            Ax=np.r_[ax, -np.ones(self.n)], l=np.r_[f, self.t_lo], u=np.r_[f, self.t_hi]
        )
        res = self._relaxed.solve(raise_error=False)
        self._last["_relaxed"] = (res.x, res.y)
        if res.info.status_val == osqp.SolverStatus.OSQP_SOLVED:
            return self.result(A, f, res.x[: self.m], False, rank_deficient, res.info.iter)
        t, iters = self._relaxed_box_qp(A, f, self.t_mid)
        return self.result(A, f, t, False, rank_deficient, res.info.iter + iters)


def dual_newton(
    A: Array,
    f: Array,
    t_mid: Array,
    t_lo: Array,
    t_hi: Array,
    lam: Array,
    reg: float,
    max_iter: int = DUAL_MAX_ITER,
    tol: float = DUAL_TOL,
) -> tuple[Array, Array, bool, int]:
    """Semismooth Newton on the dual of the least-distance problem with box bounds.

    The primal minimiser for multipliers λ is ``t(λ) = clip(t_m + Aᵀλ, t_lo, t_hi)``;
    the concave dual has gradient ``f − A t(λ) − reg·λ`` and generalised Hessian
    ``−(A D Aᵀ + reg I)`` with D the free-variable indicator. ``reg = 0`` is the exact
    problem; ``reg = 1/w`` would be the relaxed one (slack ``−λ/w``), but that dual is
    badly conditioned for large w, so the relaxed problem goes to :func:`box_qp`.
    A backtracking (Armijo) line search globalises the iteration; on a piecewise
    quadratic dual it converges in a few steps once the active set settles.

    Returns ``(t, λ, converged, iterations)``. Non-convergence with ``reg = 0``
    means the bounded problem is infeasible (the dual is unbounded above). A run that
    ends its iterations within :data:`STALL_ACCEPT` × tolerance counts as converged:
    that is round-off at degenerate optima (LICQ fails), not infeasibility.
    """
    scale = (
        1.0 + float(np.abs(f).max(initial=0.0)) + float(np.abs(A).sum(axis=1).max()) * t_hi.max()
    )
    threshold = tol * scale

    def evaluate(lam_: Array) -> tuple[Array, Array, Array, float]:
        z = t_mid + A.T @ lam_
        t = np.minimum(np.maximum(z, t_lo), t_hi)
        grad = f - A @ t - reg * lam_
        d = t - t_mid
        value = 0.5 * d @ d - lam_ @ (A @ t - f) - 0.5 * reg * lam_ @ lam_
        return z, t, grad, value

    z, t, grad, value = evaluate(lam)
    eye = np.eye(A.shape[0])
    floor = 1e-10 * (1.0 + float(np.sum(A * A)))
    for it in range(max_iter):
        if np.abs(grad).max() <= threshold:
            return t, lam, True, it
        free = (z > t_lo) & (z < t_hi)
        H = (A * free) @ A.T + reg * eye
        exact = np.linalg.eigvalsh(H)[0] >= floor
        if not exact:
            H += floor * eye  # too few free tensions: Levenberg-regularised step
        step = np.linalg.solve(H, grad)
        slope = step @ grad
        s = 1.0
        while True:
            lam_new = lam + s * step
            z_new, t_new, grad_new, value_new = evaluate(lam_new)
            if value_new >= value + 1e-4 * s * slope:
                break
            if (
                s == 1.0
                and exact
                and np.array_equal(z_new <= t_lo, z <= t_lo)
                and np.array_equal(z_new >= t_hi, z >= t_hi)
            ):
                # Every tension on the same side of its bounds at both ends of the step (so
                # along all of it, z being linear in λ): the dual is one quadratic piece there
                # and the full step is its exact maximiser; near the optimum the value test
                # only sees round-off.
                break
            s *= 0.5
            if s < 1e-30:
                break
        lam, z, t, grad, value = lam_new, z_new, t_new, grad_new, value_new
        if not np.isfinite(value) or np.abs(lam).max() > 1e12:
            break
    # Out of iterations: near round-off (degenerate optima where LICQ fails, where the
    # regularised steps crawl) this is convergence; an infeasible problem's gradient is
    # orders of magnitude larger.
    return t, lam, bool(np.abs(grad).max() <= STALL_ACCEPT * threshold), max_iter


def box_qp(
    H: Array, q: Array, t_lo: Array, t_hi: Array, t0: Array, max_iter: int = BOX_MAX_ITER
) -> tuple[Array, int]:
    """Exact primal active-set method for ``min ½ tᵀHt + qᵀt`` with box bounds, H ≻ 0.

    Starts from ``clip(t0)`` with the bounds it touches as the working set, and
    terminates finitely (Nocedal & Wright, Alg. 16.3, specialised to bounds). Used
    for the relaxed problem, whose Hessian ``I + w AᵀA`` is too ill-conditioned for
    the dual iteration when w is large.
    """
    t = np.minimum(np.maximum(t0, t_lo), t_hi)
    at_lo = t <= t_lo
    at_hi = t >= t_hi
    for it in range(max_iter):
        free = ~(at_lo | at_hi)
        target = t.copy()
        if free.any():
            rhs = -q[free] - H[np.ix_(free, ~free)] @ t[~free]
            target[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        step = target - t
        below = free & (target < t_lo)
        above = free & (target > t_hi)
        if not (below.any() or above.any()):
            t = target
            g = H @ t + q  # bound multipliers: g >= 0 at lower, g <= 0 at upper
            wrong = np.where(at_lo, -g, 0.0) + np.where(at_hi, g, 0.0)
            k = int(np.argmax(wrong))
            if wrong[k] <= 1e-12 * (1.0 + np.abs(g).max()):
                return t, it + 1
            at_lo[k] = at_hi[k] = False
            continue
        # Longest feasible step towards the target; the blocking bound joins the set.
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(below, (t_lo - t) / step, np.where(above, (t_hi - t) / step, np.inf))
        k = int(np.argmin(ratio))
        t = t + ratio[k] * step
        if below[k]:
            t[k] = t_lo[k]
            at_lo[k] = True
        else:
            t[k] = t_hi[k]
            at_hi[k] = True
    raise RuntimeError("box QP active-set method did not terminate")


class DualNewtonTensionSolver(BoundedProblem):
    """Exact, fast solver: :func:`dual_newton` warm-started from the previous multipliers,
    and :func:`box_qp` warm-started from the previous solution for the relaxed problem."""

    def _init_solver(self) -> None:
        self._lam = np.zeros(self.n)
        self._t_relaxed = self.t_mid.copy()

    @property
    def warm_start(self) -> tuple[Array, Array]:
        """``(λ, t_relaxed)`` the next solve starts from: the last exact multipliers and
        the last relaxed solution (copies)."""
        return self._lam.copy(), self._t_relaxed.copy()

    def solve(self, A: Array, f: Array) -> TensionResult:
        """Solve for one ``(A, f)``; falls back to the relaxed problem when infeasible."""
        self._check(A, f)
        rank_deficient = wrench_rank(A) < self.n
        if not rank_deficient:
            t, lam, ok, iters = self._exact_dual_newton(A, f, self._lam)
            if ok:
                self._lam = lam
                return self.result(A, f, t, True, False, iters)
        t, iters = self._relaxed_box_qp(A, f, self._t_relaxed)
        self._t_relaxed = t
        return self.result(A, f, t, False, rank_deficient, iters)


def make_tension_solver(
    kind: Literal["osqp", "dual_newton"],
    num_cables: int,
    num_task_dofs: int,
    t_min: float,
    t_max: float,
    relax_weight: float = 1e4,
) -> TensionSolver:
    """Build the solver named by ``kind`` (config field ``tension.solver``)."""
    if kind == "osqp":
        return OsqpTensionSolver(num_cables, num_task_dofs, t_min, t_max, relax_weight)
    if kind == "dual_newton":
        return DualNewtonTensionSolver(num_cables, num_task_dofs, t_min, t_max, relax_weight)
    raise ValueError(f"tension solver must be one of {{'osqp', 'dual_newton'}}, got {kind!r}")

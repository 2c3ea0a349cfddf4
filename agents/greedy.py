"""A model-based greedy optimiser of the predicted tension balance (non-learning reference).

Method (per env step, privileged state from the :class:`TransportCore`):

1. **Predict the cable directions** a horizon ``h`` ahead for a candidate action a.
   The env turns a into a target rate T (action frame, :meth:`ActionInterface.target_rates`)
   that its critically damped filter (natural frequency w = 1/τ) follows from its
   current state ``(r0, ṙ0)``; the rate's integral over h is, in closed form,
   ``φ = T (h − I − wJ) + r0 (I + wJ) + ṙ0 J`` with ``I = (1 − e^{−wh})/w``,
   ``J = (1 − e^{−wh}(1 + wh))/w²``. Each reference direction (in the action frame)
   is rotated by ``exp([φ]×)``; in the payload frame it is then carried by the payload
   reference rotation at ``t + h``. (``action_delay_steps`` is not modelled.)
2. **Predict the tensions**: the wrench map ``J_R`` (``wrench_matrix``) at the
   payload's reference pose at ``t + h`` (``b = R_d b_L``) with the predicted n'; the
   desired wrench is the current one (``core.last.wrench_d``) plus the change of the
   reference's feed-forward wrench ``B_L ẍ_d + C_L ẋ_d − g_L`` from t to t + h. The
   bounded distribution is solved per candidate from scratch, never with the core's
   own solver (its warm start is left alone), so each result is a pure function of
   the problem and the policy is deterministic. By default the solve is the solvers'
   relaxed problem with a stiff weight (w = 1e8; :func:`~rcdpr_env.core.tension.box_qp`,
   exact active set): within 4e-5 N of the exact distribution when that is feasible,
   and bounded in cost when it is not, where the exact dual Newton iteration of
   :class:`~rcdpr_env.core.tension.DualNewtonTensionSolver` (``exact=True``) spends
   10–20 ms per candidate before falling back.
3. **Cost** = ``mean_i ((t_i − t_m)/h_t)²`` (the env's unweighted tension-balance
   cost) plus penalties that keep the greedy physical and robust:
   ``residual_weight · |A t − f|²`` (N², the wrench an infeasible distribution misses),
   ``conditioning_weight · max(0, 1 − σ_min(A)/min_singular)²`` (the default ring has
   σ_min ≈ 0.02 at rest, where 0.5° of direction error moves tensions by 0.5 N),
   ``separation_weight · Σ_pairs max(0, 1 − d_ij / (1.5 d_safe))²`` on the predicted
   drone positions ``p + b + ρ n'``, ``clearance_weight · Σ_pairs max(0, 1 − c_ij /
   0.1 m)²`` on the cable-cable distances, and ``cone_weight · Σ_i excess_i²`` (rad²)
   on tilts from the vertical outside ``tilt_range_deg``. Without the cone the
   optimum hangs cables below the payload (balanced tensions, then ground contact).
4. **Step**: forward finite differences (step ``fd_step``) over the 2m action entries
   around the current action, a step of length ``step_size`` along the normalised
   −gradient, clipped to [−1, 1], then a line search over ``step_size · 2^−k``
   (k < ``line_search``) that keeps the best predicted cost; if none improves, the
   current action is kept. Up to ``iterations`` such steps per env step (it stops at
   the first that does not improve).

With m = 8 one step costs 2m + 1 + ``line_search`` = 21 solves, 63 at most per env step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.dynamics import payload_terms
from rcdpr_env.core.geometry import Array, cross, exp_so3, tangent_basis
from rcdpr_env.core.tension import DualNewtonTensionSolver, box_qp
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.sim.references import PayloadReference

__all__ = ["GreedyTension"]

CLEARANCE = 0.1
"""m: cable-cable distance below which the clearance penalty starts (as the reward's term)."""


class GreedyTension:
    """Greedy descent of the predicted tension-balance cost (see the module docstring)."""

    def __init__(
        self,
        horizon: float = 0.3,
        fd_step: float = 0.05,
        step_size: float = 0.5,
        line_search: int = 4,
        separation_weight: float = 1.0,
        residual_weight: float = 1.0,
        relax_weight: float = 1e8,
        exact: bool = False,
        clearance_weight: float = 1.0,
        tilt_range_deg: tuple[float, float] = (20.0, 80.0),
        cone_weight: float = 100.0,
        conditioning_weight: float = 1.0,
        min_singular: float = 0.05,
        iterations: int = 3,
    ) -> None:
        if horizon <= 0 or fd_step <= 0 or step_size <= 0 or line_search < 1:
            raise ValueError("need horizon, fd_step, step_size > 0 and line_search >= 1")
        self.horizon = float(horizon)
        self.fd_step = float(fd_step)
        self.step_size = float(step_size)
        self.line_search = int(line_search)
        self.separation_weight = float(separation_weight)
        self.residual_weight = float(residual_weight)
        self.relax_weight = float(relax_weight)
        self.exact = bool(exact)
        self.clearance_weight = float(clearance_weight)
        self.tilt_range_deg = (float(tilt_range_deg[0]), float(tilt_range_deg[1]))
        self._tilt_min, self._tilt_max = np.radians(self.tilt_range_deg)
        self.cone_weight = float(cone_weight)
        self.conditioning_weight = float(conditioning_weight)
        self.min_singular = float(min_singular)
        self.iterations = int(iterations)
        self.action = np.zeros((0, 2))
        self.last_cost = float("nan")

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Start from the zero action (deterministic: the seed is not used)."""
        self.action = np.zeros((core.num_agents, 2))
        self.last_cost = float("nan")

    # ------------------------------------------------------------------ prediction
    def _setup(self, core: TransportCore) -> None:
        """Everything the cost of a candidate needs that does not depend on it."""
        loop, task, h = core.loop, core.task, self.horizon
        t = loop.sim.time
        ref_now = loop.reference.sample(t)
        ref_h = loop.reference.sample(t + h)
        self._payload_frame = task.action_frame == "payload"
        self._n_a = loop.n_ref @ ref_now.rotation if self._payload_frame else loop.n_ref.copy()
        self._u, self._v = tangent_basis(self._n_a)
        w = 1.0 / task.action_time_constant
        decay = np.exp(-w * h)
        I = (1.0 - decay) / w
        J = (1.0 - decay * (1.0 + w * h)) / w**2
        self._c_target = task.max_rate * (h - I - w * J)
        self._phi_free = core.rates.rate * (I + w * J) + core.rates.rate_dot * J
        self._R_h = ref_h.rotation
        b = loop.attach_local @ ref_h.rotation.T
        self._b = b
        self._base = ref_h.position + b  # attachment points at t + h
        self._rho = loop.lengths
        current = core.last.wrench_d if core.last is not None else self._feed_forward(core, ref_now)
        wrench = current + self._feed_forward(core, ref_h) - self._feed_forward(core, ref_now)
        self._S = loop.selection
        self._f = self._S @ wrench
        tension = core.system.tension
        self._t_min, self._t_max = tension.t_min, tension.t_max
        self._relax = core.system.td_relax_weight
        m = core.num_agents
        self._t_lo, self._t_hi = np.full(m, tension.t_min), np.full(m, tension.t_max)
        self._t_mid = np.full(m, 0.5 * (tension.t_min + tension.t_max))
        self._sep_scale = 1.5 * core.safe_distance
        self._iu = np.triu_indices(core.num_agents, 1)

    @staticmethod
    def _feed_forward(core: TransportCore, ref: PayloadReference) -> Array:
        """Reference wrench ``B_L ẍ_d + C_L ẋ_d − g_L`` about O_L (world frame)."""
        B, bias, g_L = payload_terms(
            core.loop.body, ref.rotation, ref.velocity[3:], core.system.gravity
        )
        return B @ ref.acceleration + bias - g_L

    def _directions(self, actions: Array) -> Array:
        """Predicted world cable directions ``(K, m, 3)`` for candidates ``(K, m, 2)``."""
        tangent = actions[..., :1] * self._u + actions[..., 1:] * self._v
        phi = self._c_target * cross(np.broadcast_to(self._n_a, tangent.shape), tangent)
        phi = phi + self._phi_free
        n = np.einsum("kmij,mj->kmi", exp_so3(phi), self._n_a)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return n @ self._R_h.T if self._payload_frame else n

    def _tensions(self, A: Array, m: int) -> Array:
        """Bounded tension distribution for ``(A, f)``, exact or stiffly relaxed."""
        if self.exact:
            solver = DualNewtonTensionSolver(m, A.shape[0], self._t_min, self._t_max, self._relax)
            return solver.solve(A, self._f).tensions
        w = self.relax_weight
        H = np.eye(m) + w * (A.T @ A)
        q = -self._t_mid - w * (A.T @ self._f)
        return box_qp(H, q, self._t_lo, self._t_hi, self._t_mid)[0]

    def costs(self, actions: Array) -> NDArray[np.float64]:
        """Predicted cost of each candidate ``(K, m, 2)`` (see the module docstring)."""
        n_all = self._directions(actions)
        K, m = n_all.shape[:2]
        half = 0.5 * (self._t_max - self._t_min)
        A_all = self._S @ np.swapaxes(wrench_matrix_batch(n_all, self._b), 1, 2)
        out = np.empty(K)
        for k in range(K):
            A = A_all[k]
            t = self._tensions(A, m)
            out[k] = float(np.mean(((t - self._t_mid) / half) ** 2))
            out[k] += self.residual_weight * float(np.sum((A @ t - self._f) ** 2))
        if self.conditioning_weight:
            smin = np.linalg.svd(A_all, compute_uv=False)[:, -1]
            out += self.conditioning_weight * np.maximum(0.0, 1.0 - smin / self.min_singular) ** 2
        drones = self._base + self._rho[:, None] * n_all
        iu, ju = self._iu
        d = np.linalg.norm(drones[:, iu] - drones[:, ju], axis=-1)
        out += self.separation_weight * np.sum(np.maximum(0.0, 1.0 - d / self._sep_scale) ** 2, 1)
        if self.clearance_weight:
            c = pair_segment_distances(self._base, drones, self._iu)
            out += self.clearance_weight * np.sum(np.maximum(0.0, 1.0 - c / CLEARANCE) ** 2, 1)
        tilt = np.arccos(np.clip(n_all[..., 2], -1.0, 1.0))
        excess = np.maximum(0.0, tilt - self._tilt_max) + np.maximum(0.0, self._tilt_min - tilt)
        out += self.cone_weight * np.sum(excess**2, axis=1)
        return out

    # ------------------------------------------------------------------ policy
    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """One greedy step from the previous action (the observations are not used)."""
        self._setup(core)
        best, best_cost = self.action, float("nan")
        for _ in range(self.iterations):
            best, best_cost, improved = self._descend(best)
            if not improved:
                break
        self.action = np.array(best, dtype=float)
        self.last_cost = float(best_cost)
        return self.action.copy()

    def _descend(self, a0: Array) -> tuple[Array, float, bool]:
        """One finite-difference gradient step with a line search from ``a0``."""
        size = a0.size
        probes = np.repeat(a0[None], size + 1, axis=0)
        flat = probes.reshape(size + 1, size)
        flat[1:] += self.fd_step * np.eye(size)
        values = self.costs(probes)
        base = float(values[0])
        grad = (values[1:] - base) / self.fd_step
        norm = float(np.linalg.norm(grad))
        if norm > 0.0:
            direction = (-grad / norm).reshape(a0.shape)
            steps = self.step_size * 0.5 ** np.arange(self.line_search)
            trials = np.clip(a0[None] + steps[:, None, None] * direction[None], -1.0, 1.0)
            trial_costs = self.costs(trials)
            k = int(np.argmin(trial_costs))
            if trial_costs[k] < base:
                return trials[k], float(trial_costs[k]), True
        return a0, base, False


def wrench_matrix_batch(n: Array, b: Array) -> Array:
    """:func:`~rcdpr_env.core.kinematics.wrench_matrix` for a batch ``n`` ``(K, m, 3)``."""
    return np.concatenate([n, cross(np.broadcast_to(b, n.shape), n)], axis=-1)


def pair_segment_distances(
    start: Array, end: Array, pairs: tuple[NDArray[np.intp], NDArray[np.intp]]
) -> Array:
    """Distances ``(K, P)`` between segments ``start[i] → end[k, i]`` for the index
    ``pairs``; the closed form of :func:`~rcdpr_env.core.geometry.segment_distances`
    (clamped closest points), batched over the K candidates."""
    i, j = pairs
    d1 = end[:, i] - start[i]
    d2 = end[:, j] - start[j]
    r = start[i] - start[j]
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    denom = a * e - b * b
    ok = denom > 1e-12
    s = np.where(ok, np.clip((b * f - c * e) / np.where(ok, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(t == t_clamped, s, np.clip((t_clamped * b - c) / a, 0.0, 1.0))
    gap = r + s[..., None] * d1 - t_clamped[..., None] * d2
    return np.linalg.norm(gap, axis=-1)

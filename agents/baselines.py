"""Model-based baselines from the paper's Sec. VI and their conversion to env actions.

Each baseline decides a world-frame cable angular velocity ω_n per cable (eq. 29,
eq. 30, or none) and converts it to the env's action: the env's target for action a
is ``max_rate · n × (a0 u + a1 v)`` in the action frame, with ``(u, v)`` the
:func:`~rcdpr_env.core.geometry.tangent_basis` of n there. That target is ⊥ n, so only
the part of ω_n that moves the cable can be realised: the desired tangent velocity
``ṅ_rel = ω_rel × n`` is projected on ``(u, v)`` and divided by ``max_rate``
(:func:`rates_to_actions`). In the payload action frame the env composes
``ω_n = ω_d + R_d ω_rel``, so ``ω_rel = R_dᵀ (ω_n − ω_d)``.

The env smooths the commanded rate with a critically damped 2nd-order filter (time
constant τ, see :class:`rcdpr_env.sim.strategies.FilteredRates`) and holds the target
for one env step: the realised rate lags a slowly varying target by about
``2τ + step_dt / 2``. Baselines that follow the payload's reference rotation therefore
evaluate it that much ahead (``lead``; the reference is planned, so this is known), which
turns a lag error of a few degrees into a fraction of one (see the tests).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import Policy
from rcdpr_agents.feedback import (
    FAULT_SEVERITY_ENTRY,
    FaultBloom,
    RadiusFeedback,
    TensionFeedback,
)
from rcdpr_agents.greedy import GreedyTension
from rcdpr_agents.open_loop import OpenLoop, Schedule, schedule_path
from rcdpr_env.core.geometry import E3, Array, cross, tangent_basis
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import formation_radius, task_names, task_spec
from rcdpr_env.envs.tasks import TaskConfig
from rcdpr_env.sim.references import quintic_smoothstep

__all__ = [
    "BASELINES",
    "TASK_SPECIFIC",
    "FixedFrame",
    "ShrinkBloom",
    "ZeroWorld",
    "baselines_for",
    "default_lead",
    "make_baseline",
    "rates_to_actions",
    "tasks_running",
]


def default_lead(core: TransportCore) -> float:
    """Lag of the env's rate filter plus half a held step (s): ``2τ + step_dt / 2``."""
    return 2.0 * core.task.action_time_constant + 0.5 * core.step_dt


def rates_to_actions(
    core: TransportCore, omega_n: Array, lead: float = 0.0, clip: bool = True
) -> NDArray[np.float64]:
    """Actions ``(m, 2)`` whose targets realise the world ω_n ``(m, 3)`` (its part ⊥ n).

    ``lead`` (s) picks the time ``t + lead`` at which the payload reference's rotation
    and ω_d are read for the payload-frame composition (0: the env's own instant, for
    which the conversion is exact). Actions are divided by ``max_rate`` and, with
    ``clip``, clipped to [−1, 1].
    """
    loop = core.loop
    n = loop.n_ref
    omega_rel = np.asarray(omega_n, dtype=float)
    if core.task.action_frame == "payload":
        t = loop.sim.time
        R_now = loop.reference.sample(t).rotation
        ref = loop.reference.sample(t + lead) if lead else loop.reference.sample(t)
        n = n @ R_now  # rows R_dᵀ n_i: the cable directions in the payload frame
        omega_rel = (omega_rel - ref.velocity[3:]) @ ref.rotation  # rows R_dᵀ (ω_n − ω_d)
    u, v = tangent_basis(n)
    n_dot = cross(omega_rel, n)
    scale = 1.0 / core.task.max_rate
    actions = np.stack([np.sum(n_dot * u, axis=1), np.sum(n_dot * v, axis=1)], axis=1) * scale
    return np.clip(actions, -1.0, 1.0) if clip else actions


class _LeadMixin:
    """Resolves the ``lead`` option at reset: None means :func:`default_lead`."""

    def __init__(self, lead: float | None = None) -> None:
        self.lead = lead
        self._lead = 0.0

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Resolve the lead for this core."""
        self._resolve_lead(core)

    def _resolve_lead(self, core: TransportCore) -> None:
        self._lead = default_lead(core) if self.lead is None else float(self.lead)


class ZeroWorld(_LeadMixin):
    """No internal motion in the world frame (ω_n = 0): cables keep their world directions.

    In the world action frame this is the zero action. In the payload frame the action
    cancels the payload's rotation, ``ω_rel = −R_dᵀ ω_d`` (read ``lead`` ahead).
    """

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """Zero action (world frame) or the action cancelling ω_d (payload frame)."""
        m = core.num_agents
        if core.task.action_frame == "world":
            return np.zeros((m, 2))
        return rates_to_actions(core, np.zeros((m, 3)), self._lead)


class FixedFrame(_LeadMixin):
    """Eq. (29): cables fixed in the payload frame, ω_ni = ω_d for every cable.

    In the payload action frame this is the zero action; in the world frame the target
    is ω_d read ``lead`` ahead.
    """

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """Zero action (payload frame) or the action realising ω_d (world frame)."""
        m = core.num_agents
        if core.task.action_frame == "payload":
            return np.zeros((m, 2))
        t = core.loop.sim.time + self._lead
        omega_d = core.loop.reference.sample(t).velocity[3:]
        return rates_to_actions(core, np.tile(omega_d, (m, 1)))


_PLAN_HORIZON = 30.0
"""s of payload reference that :meth:`ShrinkBloom.window_schedule` looks at."""

_MIN_ANGLE = np.radians(10.0)
"""Smallest cable angle from the vertical that a planned shrink goes to (rad)."""

_SEPARATION_MARGIN = 0.03
"""m above the env's safe drone distance that a planned shrink keeps."""


def _bracket(
    pred: Callable[[float], bool], lo: float, hi: float, tol: float = 1e-3
) -> tuple[float, float]:
    """Bisect ``[lo, hi]``, where the monotone ``pred`` changes value, down to ``tol``:
    ``(a, b)`` with ``pred(a) == pred(lo)`` and ``pred(b) == pred(hi)``."""
    first = pred(lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pred(mid) == first else (lo, mid)
    return lo, hi


class ShrinkBloom(_LeadMixin):
    """Eq. (30): ω_ni = α (n_i × e3); α > 0 shrinks (cables towards vertical), α < 0 blooms.

    ``frame="world"`` is the paper's law, written for a payload that only translates (its
    experiment). ``frame="payload"`` applies it relative to the payload reference,
    ``ω_ni = ω_d + α (n_i × R_d e3)``: cables turn towards the payload's z axis while
    following its rotation; with α = 0 it is eq. (29). On a rotating payload the world
    law with α = 0 holds the cables still while the payload turns under them, and on
    the ``balance`` task the tension distribution becomes infeasible within 1.5 s.
    ``frame=None`` (default) uses the task's action frame.

    α comes from ``schedule``, windows ``(t_start, t_end, alpha)`` that add up (with an
    optional quintic ``ramp`` in and out, s; 0 gives steps, which the env's filter
    smooths), or, when ``radius_gain`` k is set, from the closed loop
    ``α = k (r − r_target(t))`` on the formation radius r (the paper allows α to be
    "the result of a closed loop strategy"), limited to ``±max_alpha`` rad/s. The
    schedule is read ``lead`` ahead so that the realised α follows it in time; the
    closed loop reads the target at the present time, as the agents see it.

    With ``window_alpha`` set, the schedule is planned per episode at :meth:`reset` from
    the scene's window and the payload reference (:meth:`window_schedule`): a shrink
    that ends just before the resting team would touch a wall, and a bloom of the same
    amount once the resting team would be clear of the window again (``gap``).

    With ``fault_bloom`` set (an amount ``s = ∫α dt``), the team blooms by ``s`` at
    ``max_alpha`` from the first step at which the health monitor's broadcast (the
    observed goal's third entry, ``drone_fault``) reports a fault: a decentralised law,
    since every drone observes the broadcast.
    """

    def __init__(
        self,
        schedule: Sequence[Sequence[float]] = (),
        ramp: float = 0.0,
        radius_gain: float | None = None,
        max_alpha: float = 0.4,
        frame: str | None = None,
        lead: float | None = None,
        window_alpha: float | None = None,
        window_margin: float = 0.06,
        window_pad: float = 0.25,
        fault_bloom: float | None = None,
    ) -> None:
        if fault_bloom is not None and not fault_bloom > 0:
            raise ValueError(f"need fault_bloom > 0, got {fault_bloom}")
        self.fault_bloom = None if fault_bloom is None else float(fault_bloom)
        self._fault_window: tuple[float, float, float] | None = None
        self.schedule = [(float(a), float(b), float(c)) for a, b, c in schedule]
        if window_alpha is not None and not 0 < window_alpha <= max_alpha:
            raise ValueError(f"need 0 < window_alpha <= max_alpha, got {window_alpha}")
        if window_margin < 0 or window_pad < 0:
            raise ValueError(
                f"need window_margin, window_pad >= 0, got {window_margin}, {window_pad}"
            )
        self.window_alpha = None if window_alpha is None else float(window_alpha)
        self.window_margin = float(window_margin)
        self.window_pad = float(window_pad)
        for k, (start, end, _) in enumerate(self.schedule):
            if end - start < 2 * ramp:
                raise ValueError(f"schedule[{k}]: window must last >= 2 * ramp = {2 * ramp} s")
        if ramp < 0 or max_alpha <= 0:
            raise ValueError(f"need ramp >= 0 and max_alpha > 0, got {ramp}, {max_alpha}")
        self.ramp = float(ramp)
        self.radius_gain = None if radius_gain is None else float(radius_gain)
        self.max_alpha = float(max_alpha)
        if frame not in (None, "world", "payload"):
            raise ValueError(f"frame must be None, 'world' or 'payload', got {frame!r}")
        self.frame = frame
        self._frame = frame or "world"
        self.lead = lead
        self._lead = 0.0

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Resolve the lead and the frame for this core; plan the window schedule."""
        self._resolve_lead(core)
        self._frame = self.frame or core.task.action_frame
        if self.window_alpha is not None:
            self.schedule = self.window_schedule(core)
        self._fault_window = None

    def window_schedule(self, core: TransportCore) -> list[tuple[float, float, float]]:
        """Shrink and bloom windows ``(t_start, t_end, α)`` for the episode just reset.

        The team is predicted rigidly on the payload reference (sampled every env step
        for :data:`_PLAN_HORIZON` s), cables turned by eq. (30) by the amount
        ``s = ∫α dt``: each cable's angle θ from the vertical follows ``dθ/dt = −α sin θ``,
        so ``tan(θ/2) = tan(θ₀/2) e^{−s}``. ``s`` is the least amount (bisection) for
        which no drone touches the window thickened and narrowed by ``window_margin``,
        but never so much that two drones come closer than the env's safe distance +
        :data:`_SEPARATION_MARGIN` or a cable closer than :data:`_MIN_ANGLE` to the
        vertical. The shrink at ``window_alpha`` (faster, up to ``max_alpha``, when time
        is short) ends ``window_pad`` s before the resting team would first touch a
        wall; the bloom by ``s`` back to rest at ``window_alpha`` starts ``window_pad`` s
        after it would last touch one. No window in the way: no schedule. The prediction
        assumes a payload that only translates (the ``gap`` reference).
        """
        scene, ref = core.scene, core.loop.reference
        alpha = self.window_alpha if self.window_alpha is not None else self.max_alpha
        times = np.arange(0.0, _PLAN_HORIZON, core.step_dt)
        samples = [ref.sample(float(t)) for t in times]
        pos = np.array([r.position for r in samples])  # (T, 3)
        rot = np.array([r.rotation for r in samples])  # (T, 3, 3)
        attach = np.einsum("tij,kj->tki", rot, np.asarray(core.system.attach_points))  # (T, m, 3)
        lengths = np.asarray(core.system.cable_lengths, dtype=float)[:, None]
        n0 = core.loop.n_ref
        theta0 = np.arccos(np.clip(n0[:, 2], -1.0, 1.0))
        norm = np.linalg.norm(n0[:, :2], axis=1, keepdims=True)
        horizontal = n0[:, :2] / np.maximum(norm, 1e-12)

        def offsets(s: float) -> Array:
            """Drone positions relative to the payload origin after shrink s, (T, m, 3)."""
            theta = 2.0 * np.arctan(np.tan(theta0 / 2) * np.exp(-s))
            n = np.column_stack([np.sin(theta)[:, None] * horizontal, np.cos(theta)])
            return attach + lengths * n

        def hits(s: float) -> NDArray[np.bool_]:
            """Per sampled time: would a drone touch the (margined) window after shrink s."""
            touching = scene.wall_hits(pos[:, None] + offsets(s), self.window_margin)
            return np.asarray(touching.any(axis=1), dtype=bool)

        def blocked(s: float) -> bool:
            """Would a drone touch the (margined) window at some time after shrink s."""
            return bool(hits(s).any())

        def crowded(s: float) -> bool:
            """Would two drones be too close after shrink s."""
            p = offsets(s)[0]
            d = np.linalg.norm(p[:, None] - p[None], axis=-1)[np.triu_indices(len(p), 1)]
            return bool(d.min() < core.safe_distance + _SEPARATION_MARGIN)

        rest = hits(0.0)
        if not rest.any():
            return []
        t_in = float(times[np.argmax(rest)])
        t_out = float(times[len(rest) - 1 - np.argmax(rest[::-1])])
        s_max = float(np.log(np.tan(theta0.max() / 2) / np.tan(_MIN_ANGLE / 2)))
        if crowded(s_max):
            s_max = 0.0 if crowded(0.0) else _bracket(crowded, 0.0, s_max)[0]
        # The least shrink that clears the window, or (when none does) as far as allowed.
        s = s_max if blocked(s_max) else _bracket(blocked, 0.0, s_max)[1]
        end = t_in - self.window_pad
        rate = min(max(alpha, s / max(end - self.ramp, 1e-9)), self.max_alpha)
        duration = s / rate + self.ramp  # a ramped window integrates to α (duration − ramp)
        start = max(0.0, end - duration)
        bloom = t_out + self.window_pad
        return [(start, start + duration, rate), (bloom, bloom + s / alpha + self.ramp, -alpha)]

    def alpha(self, t: float, core: TransportCore | None = None) -> float:
        """α at time t: scheduled, or the radius feedback (needs ``core``).

        The feedback compares the radius measured now with the target *now*, whatever
        ``t`` (:meth:`act` asks ``lead`` ahead): the agents observe only the present
        target, and a target read ahead would preview every jump by the lead.
        """
        if self.radius_gain is not None:
            if core is None or core.last is None:
                return 0.0
            out = core.last
            r = formation_radius(out.payload.position, out.drones.position)
            a = self.radius_gain * (r - core.scene.target_radius(core.loop.sim.time))
            return float(np.clip(a, -self.max_alpha, self.max_alpha))
        value = 0.0
        fault = [] if self._fault_window is None else [self._fault_window]
        windows = [*self.schedule, *fault]
        for start, end, amp in windows:
            if self.ramp == 0.0:
                value += amp if start <= t < end else 0.0
                continue
            up = quintic_smoothstep((t - start) / self.ramp)[0]
            down = quintic_smoothstep((end - t) / self.ramp)[0]
            value += amp * up * down
        return float(np.clip(value, -self.max_alpha, self.max_alpha))

    def omega(self, core: TransportCore, t: float) -> Array:
        """World ω_n ``(m, 3)`` of eq. (30) at time t on the reference cable directions
        (the closed loop's α is the present feedback whatever t, :meth:`alpha`)."""
        n = core.loop.n_ref
        alpha = self.alpha(t, core)
        if self._frame == "world":
            return alpha * cross(n, np.broadcast_to(E3, n.shape))
        ref = core.loop.reference.sample(t)
        axis = np.broadcast_to(ref.rotation[:, 2], n.shape)
        return ref.velocity[3:] + alpha * cross(n, axis)

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """Project α (n × e3) on the action basis (payload rotation read ``lead`` ahead)."""
        t = core.loop.sim.time
        bloom, reported = self.fault_bloom, observations[0, FAULT_SEVERITY_ENTRY] > 0
        if bloom is not None and reported and self._fault_window is None:
            duration = bloom / self.max_alpha + self.ramp
            self._fault_window = (t, t + max(duration, 2 * self.ramp), -self.max_alpha)
        return rates_to_actions(core, self.omega(core, t + self._lead), self._lead)


BASELINES = (
    "zero",
    "fixed-frame",
    "shrink-bloom",
    "greedy",
    "tension-feedback",
    "radius-feedback",
    "fault-bloom",
    "open-loop",
)

TASK_SPECIFIC = ("shrink-bloom", "radius-feedback", "fault-bloom")
"""Baselines that run only on the tasks whose scene gives their settings
(:attr:`rcdpr_env.envs.scenes.Scene.baseline_options`); ``open-loop`` runs on the tasks
with a searched schedule (:func:`rcdpr_agents.open_loop.schedule_path`); the others run on
every task."""

_CONFIGURABLE = ("shrink-bloom", "tension-feedback", "radius-feedback", "fault-bloom")
"""Baselines whose class takes keyword options (:func:`make_baseline`)."""


def baselines_for(task: str) -> tuple[str, ...]:
    """The :data:`BASELINES` that ``task`` can run, in that order."""
    options = task_spec(task).scene.baseline_options
    searched = schedule_path(task).is_file()
    return tuple(
        name
        for name in BASELINES
        if (name not in TASK_SPECIFIC or name in options) and (name != "open-loop" or searched)
    )


def make_baseline(name: str, task: str | TaskConfig, **options: Any) -> Policy:
    """Baseline ``name`` (one of :data:`BASELINES`) with its defaults for ``task``.

    The defaults are the task scene's :attr:`~rcdpr_env.envs.scenes.Scene.baseline_options`;
    ``options`` override them (keyword arguments of the baseline's class, e.g.
    ``window_margin`` of shrink-bloom); a wrong one raises ``ValueError`` naming it, as
    does a baseline that ``task`` cannot run (:func:`baselines_for`).
    """
    task_name = task.name if isinstance(task, TaskConfig) else str(task)
    factories: dict[str, Callable[..., Policy]] = {
        "zero": ZeroWorld,
        "fixed-frame": FixedFrame,
        "shrink-bloom": ShrinkBloom,
        "greedy": GreedyTension,
        "tension-feedback": TensionFeedback,
        "radius-feedback": RadiusFeedback,
        "fault-bloom": FaultBloom,
        "open-loop": lambda: OpenLoop(Schedule.load(task_name)),
    }
    if name not in factories:
        raise ValueError(f"unknown baseline {name!r}; choose one of {BASELINES}")
    if name == "open-loop" and name not in baselines_for(task_name):
        raise ValueError(
            f"baseline 'open-loop' has no schedule for task {task_name!r} "
            f"({schedule_path(task_name)}: python -m rcdpr_train.engines.open_loop --task "
            f"{task_name} searches one); it runs on {tasks_running(name)}"
        )
    if name not in baselines_for(task_name):
        raise ValueError(
            f"baseline {name!r} needs settings that task {task_name!r} does not give (its "
            f"scene's baseline_options); it runs on {tasks_running(name)}"
        )
    if options and name not in _CONFIGURABLE:
        raise ValueError(f"baseline {name!r} takes no options, got {sorted(options)}")
    defaults = task_spec(task_name).scene.baseline_options.get(name, {})
    try:
        return factories[name](**{**defaults, **options})
    except TypeError as err:
        raise ValueError(f"bad options for baseline {name!r}: {err}") from None


def tasks_running(name: str) -> tuple[str, ...]:
    """The registered tasks that run baseline ``name``."""
    return tuple(task for task in task_names() if name in baselines_for(task))

"""The policy interface shared by baselines and learned agents, and an episode runner.

A :class:`Policy` maps the per-agent observation matrix ``(m, obs_dim)`` to actions
``(m, 2)`` in [−1, 1] (one tangent rate pair per cable, see
:mod:`rcdpr_env.envs.core`). It also receives the :class:`TransportCore`: model-based
baselines read the privileged simulator state from it, learned policies use only the
observations. The helpers convert between this matrix form and the flat Gymnasium
and dict PettingZoo forms, so one policy drives either API.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.core.geometry import Array, cross, tangent_basis
from rcdpr_env.envs.core import StepOutcome, TransportCore
from rcdpr_env.envs.spaces import ACTION_DIM
from rcdpr_env.envs.terminations import termination_reason

__all__ = [
    "EpisodeStats",
    "Policy",
    "gym_action",
    "observations_from_gym",
    "observations_from_parallel",
    "parallel_actions",
    "run_episode",
    "tension_balance_cost",
]


@runtime_checkable
class Policy(Protocol):
    """Chooses every agent's internal-motion action; usable with both env faces."""

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Start an episode (called after ``core.reset``); ``seed`` for stochastic policies."""
        ...

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """Actions ``(m, 2)`` in [−1, 1] for observations ``(m, obs_dim)``."""
        ...


# ---------------------------------------------------------------------- API conversions
def offset_as_rate_actions(
    core: TransportCore, offset: NDArray[np.floating], who: str
) -> NDArray[np.float64]:
    """Actions of ``core``'s interface that steer the cables to the offset-mode targets
    ``offset`` ``(m, 2)``: the offsets themselves in the offset mode, in the rate mode the
    rates of the offset mode's proportional law (commanded as every baseline is). ``who``
    names the policy in the error for another mode."""
    interface, task = core.actions, core.task
    offset = np.clip(np.asarray(offset, dtype=float), -1.0, 1.0)
    if task.action_mode == "offset":
        return offset
    if task.action_mode != "rate":
        raise ValueError(f"{who} acts in the rate or offset mode, not {task.action_mode!r}")
    n = core.frame_directions()
    omega = interface.offset_rates(n, offset)  # the target rate, in the action frame
    u, v = tangent_basis(n)
    n_dot = cross(omega, n)  # rate mode: omega = max_rate · n × (a0 u + a1 v)
    rates = np.stack([np.sum(n_dot * u, axis=1), np.sum(n_dot * v, axis=1)], axis=1)
    return np.clip(rates / task.max_rate, -1.0, 1.0)


def gym_action(actions: NDArray[np.floating]) -> NDArray[np.float32]:
    """Flat Gymnasium action ``(2m,)``: agent i's pair at entries ``2i, 2i + 1``."""
    return np.asarray(actions, dtype=np.float32).reshape(-1)


def parallel_actions(
    actions: NDArray[np.floating], agents: Sequence[str]
) -> dict[str, NDArray[np.float32]]:
    """PettingZoo action dict: row i of ``actions`` goes to ``agents[i]``.

    Pass the env's ``possible_agents`` (``drone_0 … drone_{m−1}``, the core's row order).
    """
    a = np.asarray(actions, dtype=np.float32)
    if a.shape != (len(agents), ACTION_DIM):
        raise ValueError(f"actions must have shape {(len(agents), ACTION_DIM)}, got {a.shape}")
    return {name: a[i].copy() for i, name in enumerate(agents)}


def observations_from_gym(obs_flat: NDArray[np.floating], m: int) -> NDArray[np.float32]:
    """Per-agent matrix ``(m, obs_dim)`` from the flat Gymnasium observation."""
    obs = np.asarray(obs_flat, dtype=np.float32)
    if obs.size % m:
        raise ValueError(f"observation of size {obs.size} does not split into {m} agents")
    return obs.reshape(m, -1)


def observations_from_parallel(
    obs_dict: Mapping[str, NDArray[np.floating]], agents: Sequence[str]
) -> NDArray[np.float32]:
    """Per-agent matrix ``(m, obs_dim)`` from a PettingZoo observation dict, rows in ``agents``
    order."""
    return np.stack([np.asarray(obs_dict[name], dtype=np.float32) for name in agents])


# ---------------------------------------------------------------------- statistics
def tension_balance_cost(
    tensions: NDArray[np.floating], t_min: float | Array, t_max: float | Array
) -> float:
    """Unweighted tension-balance cost ``mean_i ((t_i − t_m)/h)²``, h half the range (of
    each cable's own bounds, where they are given per cable)."""
    h = 0.5 * (t_max - t_min)
    return float(np.mean(((np.asarray(tensions) - (t_min + h)) / h) ** 2))


@dataclass
class EpisodeStats:
    """Per-episode statistics of :func:`run_episode` (means are over env steps)."""

    total_reward: float
    steps: int
    termination_reason: str | None  # None: ran to ``max_steps``
    tension_balance_cost: float  # mean over steps of the unweighted cost
    min_tension_margin: float  # N, closest commanded tension to either bound
    mean_position_error: float  # m
    mean_formation_error: float  # m
    tension_cmd: NDArray[np.float64] | None = None  # (T, m) when recorded
    formation_radius: NDArray[np.float64] | None = None  # (T,) when recorded
    actions: NDArray[np.float64] | None = None  # (T, m, 2) when recorded
    time: NDArray[np.float64] | None = None  # (T,) info["time"]: the step's last control tick


StepCallback = Callable[[TransportCore, NDArray[np.float64], StepOutcome], None]


def run_episode(
    core: TransportCore,
    policy: Policy,
    seed: int | None,
    max_steps: int = MAX_EPISODE_STEPS,
    record: bool = False,
    on_step: StepCallback | None = None,
) -> EpisodeStats:
    """Drive ``core`` directly with ``policy`` for one episode and summarise it.

    Resets with ``np.random.default_rng(seed)``, then steps until termination or
    ``max_steps``. ``on_step(core, actions, outcome)`` is called after every step
    (for tests and logging that need more than the summary).
    """
    obs, _ = core.reset(np.random.default_rng(seed))
    policy.reset(core, seed)
    t_min = core.system.tension.t_min
    total = 0.0
    reason: str | None = None
    costs: list[float] = []
    margins: list[float] = []
    pos_err: list[float] = []
    form_err: list[float] = []
    tensions: list[NDArray[np.float64]] = []
    radii: list[float] = []
    acts: list[NDArray[np.float64]] = []
    times: list[float] = []
    steps = 0
    for _ in range(max_steps):
        actions = np.asarray(policy.act(obs, core), dtype=np.float64)
        out = core.step(actions)
        steps += 1
        info = out.info
        t = np.asarray(info["tension_cmd"], dtype=np.float64)
        t_max = np.asarray(info["tension_max"], dtype=np.float64)  # each cable's, now
        total += out.reward
        costs.append(tension_balance_cost(t, t_min, t_max))
        margins.append(float(min(np.min(t - t_min), np.min(t_max - t))))
        pos_err.append(float(info["payload_pos_err"]))
        form_err.append(float(info["formation_err"]))
        if record:
            tensions.append(t.copy())
            radii.append(float(info["formation_radius"]))
            acts.append(actions.copy())
            times.append(float(info["time"]))
        if on_step is not None:
            on_step(core, actions, out)
        obs = out.observations
        if out.terminated:
            reason = termination_reason(info) or None
            break
    return EpisodeStats(
        total_reward=total,
        steps=steps,
        termination_reason=reason,
        tension_balance_cost=float(np.mean(costs)) if costs else float("nan"),
        min_tension_margin=float(np.min(margins)) if margins else float("nan"),
        mean_position_error=float(np.mean(pos_err)) if pos_err else float("nan"),
        mean_formation_error=float(np.mean(form_err)) if form_err else float("nan"),
        tension_cmd=np.array(tensions) if record else None,
        formation_radius=np.array(radii) if record else None,
        actions=np.array(acts) if record else None,
        time=np.array(times) if record else None,
    )

"""Named reward terms (Gymnasium MuJoCo v5 style): each a small function, weighted by config.

Every term is a *weighted* contribution, so ``sum(terms.values())`` is the reward
exactly. Penalties are written as negative contributions; ``alive`` is a positive
per-step bonus that makes surviving worth more than ending an episode early.

===============  ================================================================
term             unweighted value (per env step)
===============  ================================================================
alive            1
tension_balance  −mean_i ((t_i − t_m)/h)²   (h = half the tension range)
tension_margin   −max(0, 1 − min_i margin_i / (0.1·2h))   (margin to either bound)
formation        −formation error / 0.1 m
separation       −Σ_pairs max(0, 1 − d_ij / (1.5 · safe distance))
cable_clearance  −Σ_pairs max(0, 1 − c_ij / 0.1 m)   (cable-cable segment distance)
tracking         −(‖p_d − p‖ / 0.05 m + ‖log(R_d Rᵀ)‖ / 0.05 rad)
smoothness       −mean_i ‖a_i − a_i,prev‖²   (actions in [−1, 1]²)
termination      −1 on the step that ends the episode early (any reason), else 0
===============  ================================================================

``termination`` prices ending the episode: where a task's penalties can outweigh the
``alive`` bonus near a hard situation (``gap`` at the window), an agent that is not yet
good would otherwise learn that an early end pays.

Per-agent rewards (:func:`agent_rewards`, the PettingZoo face's rewards with
``agent_reward: local``) split the team reward so that drone i is credited with what
its own cable does: the terms that are a mean over cables (tension balance,
smoothness) give drone i its own summand, the pair penalties (separation, cable
clearance) give each drone of a pair half the pair's penalty (times m, so that the
mean is the sum), and the others (alive, margin, formation, tracking, termination)
are shared.
The mean over agents of the per-agent rewards is the team reward exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rcdpr_env.core.geometry import Array


@dataclass(frozen=True)
class RewardInputs:
    """Quantities the reward terms read at the end of an env step."""

    tension_cmd: Array
    t_min: Array  # (m,) each cable's bounds now
    t_max: Array  # (m,)
    formation_error: float
    drone_distances: Array  # (m, m), inf on the diagonal
    safe_distance: float
    cable_distances: Array  # (m, m), inf on the diagonal
    position_error: float
    rotation_error: float
    action: Array  # (m, 2)
    previous_action: Array  # (m, 2)
    terminated: bool = False  # the step ends the episode early


def tension_balance(x: RewardInputs) -> float:
    """Spread of the commanded tensions around the middle of each cable's range."""
    h = 0.5 * (x.t_max - x.t_min)
    t_mid = x.t_min + h
    return -float(np.mean(((x.tension_cmd - t_mid) / h) ** 2))


def tension_margin(x: RewardInputs) -> float:
    """Penalty once a tension comes within 10 % of its cable's range to either bound."""
    margin = np.minimum(x.tension_cmd - x.t_min, x.t_max - x.tension_cmd)
    return -max(0.0, 1.0 - float(np.min(margin / (0.1 * (x.t_max - x.t_min)))))


def _pair_penalty(distances: Array, scale: float) -> float:
    upper = np.triu_indices(distances.shape[0], 1)
    return -float(np.sum(np.maximum(0.0, 1.0 - distances[upper] / scale)))


TERMS = {
    "alive": lambda x: 1.0,
    "tension_balance": tension_balance,
    "tension_margin": tension_margin,
    "formation": lambda x: -x.formation_error / 0.1,
    "separation": lambda x: _pair_penalty(x.drone_distances, 1.5 * x.safe_distance),
    "cable_clearance": lambda x: _pair_penalty(x.cable_distances, 0.1),
    "tracking": lambda x: -(x.position_error / 0.05 + x.rotation_error / 0.05),
    "smoothness": lambda x: -float(np.mean(np.sum((x.action - x.previous_action) ** 2, axis=1))),
    "termination": lambda x: -1.0 if x.terminated else 0.0,
}

TERM_DOCS = {
    "alive": "1",
    "tension_balance": "−mean_i ((t_i − t_m)/h)² (commanded tensions)",
    "tension_margin": "−max(0, 1 − min_i margin_i / (0.1 · 2h)) (margin to either bound)",
    "formation": "−formation error / 0.1 m",
    "separation": "−Σ_pairs max(0, 1 − d_ij / (1.5 · safe distance))",
    "cable_clearance": "−Σ_pairs max(0, 1 − c_ij / 0.1 m) (cable-cable segment distance)",
    "tracking": "−(\\|p_d − p\\| / 0.05 m + \\|log(R_d Rᵀ)\\| / 0.05 rad)",
    "smoothness": "−mean_i \\|a_i − a_i,prev\\|² (clipped actions)",
    "termination": "−1 on the step that ends the episode early (any reason), else 0",
}
"""Each term's unweighted value per env step, as :data:`TERMS` computes it: the env card's
reward table is built from these (:mod:`rcdpr_env.envs.card`)."""


def _own_pair_penalty(distances: Array, scale: float) -> Array:
    """Per agent: m/2 × its pairs' penalties (the mean over agents is the pair sum)."""
    m = distances.shape[0]
    penalty = np.maximum(0.0, 1.0 - distances / scale)  # the inf diagonal gives 0
    return -0.5 * m * penalty.sum(axis=1)


AGENT_TERMS = {
    "tension_balance": lambda x: (
        -(((x.tension_cmd - 0.5 * (x.t_min + x.t_max)) / (0.5 * (x.t_max - x.t_min))) ** 2)
    ),
    "separation": lambda x: _own_pair_penalty(x.drone_distances, 1.5 * x.safe_distance),
    "cable_clearance": lambda x: _own_pair_penalty(x.cable_distances, 0.1),
    "smoothness": lambda x: -np.sum((x.action - x.previous_action) ** 2, axis=1),
}
"""Unweighted per-agent values of the terms that split over agents (mean = team term)."""


def agent_rewards(
    x: RewardInputs,
    weights: dict[str, float],
    terms: dict[str, float],
    values: Mapping[str, Array] | None = None,
) -> Array:
    """Per-agent rewards ``(m,)``: own share of each splittable term, the rest shared.

    ``terms`` are the team's weighted terms (:func:`reward_terms`); the mean of the
    result is their sum. ``values`` may hold unweighted per-agent terms computed
    elsewhere (the compiled readout), used in place of :data:`AGENT_TERMS`'s functions.
    """
    m = x.tension_cmd.shape[0]
    given = values or {}
    shared = sum(v for name, v in terms.items() if name not in AGENT_TERMS)
    out = np.full(m, float(shared))
    for name, term in AGENT_TERMS.items():
        weight = float(weights.get(name, 0.0))
        if weight:
            out += weight * (given[name] if name in given else term(x))
    return out


INFO_PREFIX = "reward_"
"""``info[INFO_PREFIX + term]`` is each weighted term (Gymnasium MuJoCo v5's flat keys)."""


def info_key(term: str) -> str:
    """The info key of a reward term: ``reward_<term>``."""
    return INFO_PREFIX + term


def terms_from_info(info: Mapping[str, Any]) -> dict[str, float]:
    """Every weighted reward term of a step's info, by name (they sum to the reward)."""
    return {name: float(info[info_key(name)]) for name in TERMS}


def reward_terms(
    x: RewardInputs, weights: dict[str, float], values: Mapping[str, float] | None = None
) -> dict[str, float]:
    """Weighted value of every term (weight 0 terms included, as 0.0). ``values`` may
    hold unweighted terms computed elsewhere (the compiled readout), used in place of
    :data:`TERMS`'s functions."""
    given = values or {}
    out = {}
    for name, term in TERMS.items():
        weight = float(weights.get(name, 0.0))
        if weight:
            out[name] = weight * (given[name] if name in given else term(x))
        else:
            out[name] = 0.0
    return out

"""Residual policies: a learned correction added to a decentralised feedback law.

A residual policy acts ``a_i = clip(law_i(o_i) + π(o_i), −1, 1)``: the law (one of
:data:`RESIDUAL_LAWS`) already does the task, and the learner only has to find what to
add to it. The trainer zeroes a fresh model's action layer (``train.residual``), so the
correction starts at exactly zero and training starts from the law's behaviour instead
of eq. 29's, without a cloning phase whose fit PPO's first updates can undo.

Only laws that read the drone's own observation qualify, so the residual policy stays
decentralised: each drone acts on its own observation, as the shipped policies do. The
same :func:`residual_actions` is applied while training (``train.residual``,
:mod:`rcdpr_train.vec`) and when acting (:class:`~rcdpr_agents.learned.LearnedPolicy`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import Policy
from rcdpr_agents.baselines import make_baseline

RESIDUAL_LAWS = ("tension-feedback", "radius-feedback")
"""The baselines a residual policy can be built on: the decentralised feedback laws of
:mod:`rcdpr_agents.feedback`, each drone's action a function of its own observation."""

RESIDUAL_ACTION_MODES = ("rate", "polar_rate")
"""The ``action_mode`` values the laws act in: their action ``(0, a_1)`` is a polar rate
in both (``a_0 = 0``: no azimuth rate, or the rest azimuth in ``polar_rate``)."""


def residual_actions(
    learned: NDArray[np.floating], law: NDArray[np.floating]
) -> NDArray[np.float64]:
    """The team's actions ``(m, 2)``: the law's plus the learned correction, clipped to
    the action box [−1, 1]."""
    return np.clip(np.asarray(law, dtype=float) + np.asarray(learned, dtype=float), -1.0, 1.0)


def residual_law(name: str, task: str) -> Policy:
    """The law ``name`` of :data:`RESIDUAL_LAWS` with its defaults for ``task``; a name
    that is not one, or a law ``task`` cannot run, raises ``ValueError``."""
    if name not in RESIDUAL_LAWS:
        raise ValueError(
            f"a residual policy is built on one of {RESIDUAL_LAWS} (decentralised laws that "
            f"read the drone's own observation), not {name!r}"
        )
    return make_baseline(name, task)

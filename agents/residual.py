"""Residual policies: a learned correction added to a decentralised feedback law or policy.

A residual policy acts ``a_i = clip(law_i(o_i) + π(o_i), −1, 1)``: the law (one of
:data:`RESIDUAL_LAWS`, or a trained run folder: a policy already trained on the task,
e.g. ``policies/formation_mappo``) already does the task, and the learner only has to
find what to add to it. The trainer zeroes a fresh model's action layer
(``train.residual``), so the correction starts at exactly zero and training starts from
the law's behaviour instead of eq. 29's, without a cloning phase whose fit PPO's first
updates can undo.

Only laws that read the drone's own observation qualify (and trained policies shared by
the drones, ``mode: shared``), so the residual policy stays decentralised: each drone acts
on its own observation, as the shipped policies do. The
same :func:`residual_actions` is applied while training (``train.residual``,
:mod:`rcdpr_train.engines.vec`) and when acting (:class:`~rcdpr_agents.learned.LearnedPolicy`).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_agents.base import Policy
from rcdpr_agents.baselines import make_baseline

RESIDUAL_LAWS = ("tension-feedback", "radius-feedback", "fault-bloom")
"""The baselines a residual policy can be built on: the decentralised feedback laws of
:mod:`rcdpr_agents.feedback`, each drone's action a function of its own observation.
Each acts in the ``action_mode`` values of its ``action_modes``: tension and radius
feedback command a polar rate ``(0, a_1)`` (``rate``, ``polar_rate``: no azimuth rate, or
the rest azimuth), fault bloom a polar offset (``offset``)."""


def residual_actions(
    learned: NDArray[np.floating], law: NDArray[np.floating]
) -> NDArray[np.float64]:
    """The team's actions ``(m, 2)``: the law's plus the learned correction, clipped to
    the action box [−1, 1]."""
    return np.clip(np.asarray(law, dtype=float) + np.asarray(learned, dtype=float), -1.0, 1.0)


def is_trained_base(name: str) -> bool:
    """Whether ``name`` names a trained run folder rather than a law of :data:`RESIDUAL_LAWS`."""
    return name not in RESIDUAL_LAWS and ("/" in name or name.startswith("."))


@functools.lru_cache(maxsize=4)
def _trained_base(name: str) -> Any:
    """The run folder's policy, loaded once per process (it holds no episode state)."""
    from rcdpr_agents.learned import LearnedPolicy, resolve_run_path

    return LearnedPolicy.load(resolve_run_path(name))


def residual_law(name: str, task: str) -> Policy:
    """The law ``name`` of :data:`RESIDUAL_LAWS` with its defaults for ``task``, or the
    policy of the run folder ``name`` (trained on ``task``; it acts in its training
    configuration, which the residual run must share). A name that is neither, a law
    ``task`` cannot run, or a folder that does not load raises ``ValueError``."""
    if is_trained_base(name):
        base = _trained_base(name)
        if base.task != task:
            raise ValueError(f"{name} was trained on task {base.task!r}, not {task!r}")
        if not base.shared:
            raise ValueError(f"{name} acts for the whole team (mode: single), not per drone")
        return base
    if name not in RESIDUAL_LAWS:
        raise ValueError(
            f"a residual policy is built on one of {RESIDUAL_LAWS} (decentralised laws that "
            f"read the drone's own observation) or a trained run folder, not {name!r}"
        )
    return make_baseline(name, task)

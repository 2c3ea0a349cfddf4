"""A decentralised tension-feedback baseline: each drone reads only its own tension.

Drone i tilts its cable away from the action frame's z axis (elevation rate, action
entry 1) in proportion to how far its commanded tension sits below the middle of the
tension range, and back towards the axis when above it::

    a_i = (0, −k · τ_i),   τ_i = (t_i − t_m) / h   (observation entry 18)

A more tilted cable carries more tension for the same vertical load, so the law drives
every tension towards the middle of its range. It uses one gain, no model and no
communication: the bar a learned per-drone policy has to clear on ``balance``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.envs.core import TransportCore

TENSION_ENTRY = 18
"""Observation entry of the drone's commanded tension ``(t − t_m)/h``."""

DEFAULT_GAIN = 0.3
"""Chosen on the tuning seeds 10000–10003 of ``balance`` (never the evaluation seeds)."""


class TensionFeedback:
    """``a_i = (0, −gain · τ_i)`` on each drone's own observation (clipped to [−1, 1])."""

    def __init__(self, gain: float = DEFAULT_GAIN) -> None:
        if not np.isfinite(gain) or gain <= 0:
            raise ValueError(f"gain must be a finite number > 0, got {gain!r}")
        self.gain = float(gain)

    def reset(self, core: TransportCore, seed: int | None) -> None:
        """Stateless: nothing to reset."""

    def act(self, observations: NDArray[np.floating], core: TransportCore) -> NDArray[np.float64]:
        """Elevation rate against each drone's own tension offset; no azimuth rate."""
        actions = np.zeros((observations.shape[0], 2))
        actions[:, 1] = -self.gain * np.asarray(observations[:, TENSION_ENTRY], dtype=float)
        return np.clip(actions, -1.0, 1.0)

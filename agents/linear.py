"""A linear policy shared by the drones, ``a_i = clip(W o_i, -1, 1)``: what ``algo: ars``
(augmented random search, :mod:`rcdpr_train.ars`) trains.

:class:`LinearModel` has the acting interface of a stable-baselines3 model (``predict``,
``observation_space``, ``action_space``, ``num_timesteps``, ``save``), so
:class:`~rcdpr_agents.learned.LearnedPolicy` acts with it, residual law and evaluation in
the training configuration included, exactly as with a network.

File format (``model.npz`` of a run folder, read with ``numpy.load``):

===============  =========  ==============  ===========================================
key              dtype      shape           meaning
===============  =========  ==============  ===========================================
weights          float64    (2, obs_dim)    W: drone i's action is ``clip(W o_i, -1, 1)``
num_timesteps    int64      ()              drone steps trained when it was saved
===============  =========  ==============  ===========================================

A checkpoint (``checkpoints/step_N.npz``) holds the same keys and the search's state.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from rcdpr_env.envs.observations import OBS_LIMIT

ACTION_DIM = 2
"""Each drone commands two numbers: its cable's rate (or offset) in K(N)."""


class LinearModel:
    """``W`` ``(2, obs_dim)`` mapping one drone's observation to its action."""

    def __init__(self, weights: NDArray[np.floating], num_timesteps: int = 0) -> None:
        weights = np.array(weights, dtype=np.float64)
        if weights.ndim != 2 or weights.shape[0] != ACTION_DIM or weights.shape[1] < 1:
            raise ValueError(f"weights must be (2, obs_dim), got shape {weights.shape}")
        if not np.all(np.isfinite(weights)):
            raise ValueError("weights must be finite")
        self.weights = weights
        self.num_timesteps = int(num_timesteps)
        obs_dim = weights.shape[1]
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (obs_dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def predict(self, observation: NDArray[np.floating], deterministic: bool = True) -> Any:
        """Actions ``(n, 2)`` for observations ``(n, obs_dim)`` (SB3's ``(action, state)``)."""
        del deterministic  # the policy has no noise
        x = np.asarray(observation, dtype=np.float64)
        return np.clip(x @ self.weights.T, -1.0, 1.0), None

    def save(self, path: str | Path) -> None:
        """``model.npz`` (see the module docstring); ``path`` is written as given."""
        with open(path, "wb") as fh:
            np.savez(fh, weights=self.weights, num_timesteps=np.int64(self.num_timesteps))

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """From a ``model.npz`` or a checkpoint; ``ValueError`` names what is wrong."""
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
                return cls(data["weights"], int(data["num_timesteps"]))
        except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as err:
            raise ValueError(f"{path}: not a linear policy ({err})") from None

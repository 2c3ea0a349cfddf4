"""A linear policy shared by the drones, ``a_i = clip(W φ(o_i), -1, 1)``: what ``algo: ars``
(augmented random search, :mod:`rcdpr_train.engines.ars`) trains.

``φ(o) = o`` by default. With ``harmonics = H > 0`` the features are ``o`` followed by
``1, cos θ_i, …, cos Hθ_i, sin θ_i, …, sin Hθ_i``, ``θ_i`` the azimuth of the drone's own
attachment point in the payload frame (read from its observation): a shared linear
policy can then give each drone its own constant command (a fixed stagger of the team,
which a function linear in ``o`` cannot: ``b_i^L`` enters ``o`` linearly, so only a
first-harmonic pattern) while the drones stay interchangeable by construction (drone i's
extra features are a function of where its cable is attached, nothing else). On a ring
of m attachment points, ``H = m/2`` spans every pattern.

:class:`LinearModel` has the acting interface of a stable-baselines3 model (``predict``,
``observation_space``, ``action_space``, ``num_timesteps``, ``save``), so
:class:`~rcdpr_agents.learned.LearnedPolicy` acts with it, residual law and evaluation in
the training configuration included, exactly as with a network.

File format (``model.npz`` of a run folder, read with ``numpy.load``):

===============  =========  ==============  ===========================================
key              dtype      shape           meaning
===============  =========  ==============  ===========================================
weights          float64    (2, n)          W: drone i's action is ``clip(W φ(o_i), -1, 1)``;
                                            ``n = obs_dim`` or ``obs_dim + 1 + 2H``
num_timesteps    int64      ()              drone steps trained when it was saved
harmonics        int64      ()              H (absent in files saved before it: 0)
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

from rcdpr_env.envs.observations import OBS_LIMIT, OBSERVATION_FIELDS
from rcdpr_env.envs.spaces import ACTION_DIM

_NAMES = [name for name, _ in OBSERVATION_FIELDS]
ATTACH = sum(size for _, size in OBSERVATION_FIELDS[: _NAMES.index("attach_point")])
"""Index of the attachment point ``b_i^L / 0.2 m`` (x, y, z) in an observation."""


def feature_count(obs_dim: int, harmonics: int) -> int:
    """Length of ``φ(o)``: the observation, plus a constant and 2H harmonics when H > 0."""
    return obs_dim + (1 + 2 * harmonics if harmonics else 0)


def features(observations: NDArray[np.float64], harmonics: int) -> NDArray[np.float64]:
    """``φ(o)`` for each row of ``observations`` ``(n, obs_dim)`` (module docstring)."""
    if not harmonics:
        return observations
    azimuth = np.arctan2(observations[:, ATTACH + 1], observations[:, ATTACH])
    orders = np.arange(1, harmonics + 1)
    angles = azimuth[:, None] * orders[None, :]
    constant = np.ones((observations.shape[0], 1))
    return np.concatenate([observations, constant, np.cos(angles), np.sin(angles)], axis=1)


class LinearModel:
    """``W`` ``(2, feature_count(obs_dim, harmonics))`` mapping one drone's observation
    features to its action."""

    def __init__(
        self, weights: NDArray[np.floating], num_timesteps: int = 0, harmonics: int = 0
    ) -> None:
        weights = np.array(weights, dtype=np.float64)
        harmonics = int(harmonics)
        if harmonics < 0:
            raise ValueError(f"harmonics must be >= 0, got {harmonics}")
        extra = feature_count(0, harmonics)
        if weights.ndim != 2 or weights.shape[0] != ACTION_DIM or weights.shape[1] <= extra:
            columns = f"obs_dim + {extra}" if extra else "obs_dim"
            raise ValueError(
                f"weights must be (2, {columns}) with {harmonics} harmonics, "
                f"got shape {weights.shape}"
            )
        if not np.all(np.isfinite(weights)):
            raise ValueError("weights must be finite")
        self.weights = weights
        self.num_timesteps = int(num_timesteps)
        self.harmonics = harmonics
        obs_dim = weights.shape[1] - extra
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (obs_dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def predict(self, observation: NDArray[np.floating], deterministic: bool = True) -> Any:
        """Actions ``(n, 2)`` for observations ``(n, obs_dim)`` (SB3's ``(action, state)``)."""
        del deterministic  # the policy has no noise
        x = features(np.asarray(observation, dtype=np.float64), self.harmonics)
        return np.clip(x @ self.weights.T, -1.0, 1.0), None

    def widened(self, harmonics: int) -> LinearModel:
        """The same policy over ``harmonics >= self.harmonics`` harmonics: the features it
        lacks get weight 0, so it acts exactly as this one."""
        if harmonics < self.harmonics:
            raise ValueError(f"cannot narrow {self.harmonics} harmonics to {harmonics}")
        obs_dim = self.observation_space.shape[0]
        weights = np.zeros((ACTION_DIM, feature_count(obs_dim, harmonics)))
        weights[:, :obs_dim] = self.weights[:, :obs_dim]
        if self.harmonics:
            old, constant = self.harmonics, obs_dim
            weights[:, constant] = self.weights[:, constant]
            cosines, sines = constant + 1, constant + 1 + harmonics
            weights[:, cosines : cosines + old] = self.weights[:, constant + 1 : constant + 1 + old]
            weights[:, sines : sines + old] = self.weights[:, constant + 1 + old :]
        return LinearModel(weights, self.num_timesteps, harmonics)

    def save(self, path: str | Path, **counters: int) -> None:
        """``model.npz`` (see the module docstring), with ``counters`` as extra integer
        keys (a training checkpoint's ``iteration``); ``path`` is written as given."""
        extra = {key: np.int64(value) for key, value in counters.items()}
        with open(path, "wb") as fh:
            np.savez(
                fh,
                weights=self.weights,
                num_timesteps=np.int64(self.num_timesteps),
                harmonics=np.int64(self.harmonics),
                **extra,
            )

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """From a ``model.npz`` or a checkpoint; ``ValueError`` names what is wrong."""
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
                harmonics = int(data["harmonics"]) if "harmonics" in data.files else 0
                return cls(data["weights"], int(data["num_timesteps"]), harmonics)
        except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as err:
            raise ValueError(f"{path}: not a linear policy ({err})") from None

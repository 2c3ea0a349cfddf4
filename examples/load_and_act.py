"""Load a run folder written by ``rcdpr-train`` and act with it for one episode.

A self-contained example of using a trained policy outside ``rcdpr-eval``: it needs only
numpy, stable-baselines3, PyYAML (to read ``config.yaml``) and ``rcdpr_env``, none of
this repository's ``agents/`` or ``train/``. The run folder's format (``config.yaml``,
``model.zip``, ``obs_norm.npz``) is documented in ``agents/learned.py``; in short:

1. build the env the policy was trained on: ``rcdpr_env.parallel_env(task=train.task,
   **train.env)``;
2. normalise every observation with ``obs_norm.npz``:
   ``clip((x - mean) / sqrt(var + epsilon), -clip, clip)`` (per drone for a shared
   policy, on the flat team observation for a single one), as float32;
3. take the model's deterministic action and clip it to [-1, 1].

Usage::

    .venv/bin/python examples/load_and_act.py policies/balance_shared --seed 1000
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

import rcdpr_env

ALGORITHMS = {"ppo": "PPO", "sac": "SAC"}
"""``train.algo`` -> the stable-baselines3 class that reads ``model.zip``."""


@dataclass
class TrainedRun:
    """A trained model with what it needs to act: its env settings and normalisation."""

    model: Any
    task: str
    env_overrides: dict[str, Any]
    shared: bool  # one policy per drone (True) or one for the whole team
    norm: dict[str, np.ndarray] | None  # obs_norm.npz's arrays, None when disabled


class Episode(NamedTuple):
    """One played episode: the team's total reward and every step's inputs and outputs."""

    reward: float
    observations: list[np.ndarray]  # (m, obs_dim) per step, drone_0 first
    actions: list[np.ndarray]  # (m, 2) per step


def load_run(run_dir: str | Path) -> TrainedRun:
    """``config.yaml``, ``model.zip`` and ``obs_norm.npz`` of a run folder."""
    run_dir = Path(run_dir)
    train = yaml.safe_load((run_dir / "config.yaml").read_text())["train"]
    algo = train.get("algo", "ppo")
    if algo == "mappo":
        raise ValueError(
            f"{run_dir}: train.algo 'mappo' (centralised critic) is not supported by this "
            "example: its policy class lives in this repository's agents/mappo.py; load it "
            "with rcdpr_agents.learned.LearnedPolicy"
        )
    if train.get("residual") is not None:
        raise ValueError(
            f"{run_dir}: a residual policy (train.residual {train['residual']!r}) adds a "
            "feedback law of this repository's agents/ to the model's action; load it with "
            "rcdpr_agents.learned.LearnedPolicy"
        )
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown train.algo {algo!r}; known: {sorted(ALGORITHMS)}")
    sb3_class = getattr(importlib.import_module("stable_baselines3"), ALGORITHMS[algo])
    model = sb3_class.load(run_dir / "model.zip", device="cpu")
    norm = None
    norm_path = run_dir / "obs_norm.npz"
    if norm_path.is_file():
        with np.load(norm_path) as data:
            if bool(data["enabled"]):
                norm = {key: np.asarray(data[key]) for key in ("mean", "var", "clip", "epsilon")}
    return TrainedRun(
        model=model,
        task=train["task"],
        env_overrides=dict(train.get("env") or {}),
        shared=train.get("mode", "single") == "shared",
        norm=norm,
    )


def normalise(x: np.ndarray, norm: dict[str, np.ndarray] | None) -> np.ndarray:
    """``clip((x - mean) / sqrt(var + epsilon), -clip, clip)`` as float32 (x when None)."""
    if norm is not None:
        std = np.sqrt(norm["var"] + float(norm["epsilon"]))
        clip = float(norm["clip"])
        x = np.clip((x - norm["mean"]) / std, -clip, clip)
    return x.astype(np.float32)


def act(run: TrainedRun, observations: np.ndarray) -> np.ndarray:
    """Deterministic ``(m, 2)`` actions in [-1, 1] for per-drone observations ``(m, obs_dim)``."""
    m = observations.shape[0]
    x = observations if run.shared else observations.reshape(1, -1)  # team: one flat vector
    action, _ = run.model.predict(normalise(x, run.norm), deterministic=True)
    return np.clip(np.asarray(action, dtype=float).reshape(m, 2), -1.0, 1.0)


def play_episode(run_dir: str | Path, seed: int = 0) -> Episode:
    """One episode of the run's policy on the env it was trained on (PettingZoo API)."""
    run = load_run(run_dir)
    env = rcdpr_env.parallel_env(task=run.task, **run.env_overrides)
    try:
        obs, _ = env.reset(seed=seed)
        agents = list(env.possible_agents)
        total, seen, done = 0.0, [], []
        while env.agents:
            matrix = np.stack([np.asarray(obs[a], dtype=np.float32) for a in agents])
            actions = act(run, matrix)
            seen.append(matrix)
            done.append(actions)
            obs, rewards, _, _, _ = env.step({a: actions[i] for i, a in enumerate(agents)})
            total += float(np.mean(list(rewards.values())))  # the team reward
        return Episode(total, seen, done)
    finally:
        env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Play one episode of a run folder's policy and print its reward."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run folder of rcdpr-train")
    parser.add_argument("--seed", type=int, default=0, help="the episode's seed")
    args = parser.parse_args(argv)
    episode = play_episode(args.run_dir, args.seed)
    print(
        f"{args.run_dir}: episode reward {episode.reward:.3f} "
        f"over {len(episode.actions)} steps (seed {args.seed})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

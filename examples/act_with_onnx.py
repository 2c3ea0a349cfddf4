"""Fly a policy exported by ``rcdpr-export`` for one episode, with onnxruntime and numpy.

What a deployment does with ``policy.onnx`` and its sidecar ``policy.json``, the env
standing in for the team's sensors: no PyTorch, no stable-baselines3, nothing of this
repository's ``agents/`` or ``train/``; ``rcdpr_env`` only makes the observations and
steps the physics. The format is in ``docs/deploy.md``; in short:

1. read the sidecar: the env settings the policy was trained in (``env``) and whether a
   row of the model's input is one drone's observation or the whole team's
   (``input.rows``: ``agent`` or ``team``);
2. every step, give each drone's float32 observation, as its own row, to the model
   (``agent``: each drone runs its own copy on what it observes; ``team``: one flat row
   of all drones' observations, drone 0 first) and send the ``actions`` it returns, already
   clipped to [-1, 1], as the drones' commands.

Usage::

    .venv/bin/rcdpr-export policies/gap_mappo --onnx /tmp/gap.onnx
    .venv/bin/python examples/act_with_onnx.py /tmp/gap.onnx --seed 1000
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import onnxruntime

import rcdpr_env


class Episode(NamedTuple):
    """One played episode: the team's total reward and every step's inputs and outputs."""

    reward: float
    observations: list[np.ndarray]  # (m, obs_dim) per step, drone_0 first
    actions: list[np.ndarray]  # (m, 2) per step


class ExportedPolicy:
    """An exported actor and its sidecar: ``act`` maps the team's observations
    ``(m, obs_dim)`` to its actions ``(m, 2)``."""

    def __init__(self, onnx_path: str | Path) -> None:
        onnx_path = Path(onnx_path)
        self.sidecar: dict[str, Any] = json.loads(onnx_path.with_suffix(".json").read_text())
        self.session = onnxruntime.InferenceSession(
            str(onnx_path), providers=["CPUExecutionProvider"]
        )
        self.team = self.sidecar["input"]["rows"] == "team"

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The drones' actions: each drone's own row through the model, or the team's."""
        x = np.asarray(observations, dtype=np.float32)
        if self.team:
            (actions,) = self.session.run(["actions"], {"observations": x.reshape(1, -1)})
            return actions.reshape(-1, 2)
        rows = [self.session.run(["actions"], {"observations": row[None]})[0] for row in x]
        return np.concatenate(rows)


def play_episode(onnx_path: str | Path, seed: int = 0) -> Episode:
    """One episode of the exported policy on the env it was trained on (PettingZoo API)."""
    policy = ExportedPolicy(onnx_path)
    settings = policy.sidecar["env"]
    env = rcdpr_env.parallel_env(task=settings["task"], **settings["overrides"])
    try:
        obs, _ = env.reset(seed=seed)
        agents = list(env.possible_agents)
        total, seen, done = 0.0, [], []
        while env.agents:
            matrix = np.stack([np.asarray(obs[a], dtype=np.float32) for a in agents])
            actions = policy.act(matrix)
            seen.append(matrix)
            done.append(actions)
            obs, rewards, _, _, _ = env.step({a: actions[i] for i, a in enumerate(agents)})
            total += float(np.mean(list(rewards.values())))  # the team reward
        return Episode(total, seen, done)
    finally:
        env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Play one episode of an exported policy and print its reward."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("onnx", type=Path, help="an ONNX file written by rcdpr-export")
    parser.add_argument("--seed", type=int, default=0, help="the episode's seed")
    args = parser.parse_args(argv)
    episode = play_episode(args.onnx, args.seed)
    print(
        f"{args.onnx}: episode reward {episode.reward:.3f} "
        f"over {len(episode.actions)} steps (seed {args.seed})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

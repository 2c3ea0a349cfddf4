"""Train MAPPO on ``balance`` with a tiny budget, then compare it with eq. (29).

MAPPO here is PPO with one actor shared by the drones, each reading its own observation,
and a centralised critic that reads the team's global state (:mod:`rcdpr_agents.mappo`).
``configs/train/balance_mappo.yaml`` is the recipe of the shipped ``balance_mappo`` policy
(1.6 M drone steps, about 10 minutes on 2 cores); this script runs it on a budget of your
choice, with ``-o`` overrides as ``rcdpr-train`` takes them::

    .venv/bin/python docs/tutorials/train_mappo.py --drone-steps 32768 --run-dir runs/mappo

A run folder holds the policy (``model.zip``, ``obs_norm.npz``), its resolved
``config.yaml``, checkpoints and TensorBoard logs; ``rcdpr-eval --policy RUN`` and
:class:`rcdpr_agents.learned.LearnedPolicy` load it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rcdpr_agents import make_baseline, run_episode
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_env.envs.core import TransportCore
from rcdpr_train.cli import train_main


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drone-steps", type=int, default=32768, help="training budget")
    parser.add_argument("--run-dir", type=Path, default=Path("runs/tutorial_mappo"))
    parser.add_argument("--n-steps", type=int, default=128, help="env steps per update and env")
    parser.add_argument("--eval-steps", type=int, default=400, help="env steps of the comparison")
    args = parser.parse_args(argv)

    # 1. Train: the shipped recipe, a smaller budget, no evaluation during training.
    code = train_main(
        [
            "--config", "balance_mappo",
            "--run-dir", str(args.run_dir),
            "-o", f"total_timesteps={args.drone_steps}",
            "-o", f"ppo.n_steps={args.n_steps}",
            "-o", f"ppo.batch_size={min(1024, 4 * 8 * args.n_steps)}",
            "-o", f"checkpoint_every={args.drone_steps}",
            "-o", "eval_episodes=0",
            "--no-progress",
        ]
    )  # fmt: skip
    if code != 0:
        return code

    # 2. Load it as any policy and run it beside eq. (29) on a seed it never saw. A
    #    trained policy runs in its training configuration (here the offset interface),
    #    the baseline through the default rate interface.
    policy = LearnedPolicy.load(args.run_dir)
    for name, agent, overrides in (
        ("fixed-frame (eq. 29)", make_baseline("fixed-frame", "balance"), {}),
        ("MAPPO", policy, dict(policy.env_overrides)),
    ):
        core = TransportCore("balance", **overrides)
        stats = run_episode(core, agent, seed=1000, max_steps=args.eval_steps)
        core.close()
        print(
            f"{name:>22}: reward {stats.total_reward:8.2f}, tension-balance cost "
            f"{stats.tension_balance_cost:.3f}, {stats.steps} steps, "
            f"ended: {stats.termination_reason or 'time limit'}"
        )
        assert np.isfinite(stats.total_reward)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Evaluate a trained policy against every baseline of its task.

Two ways: ``rcdpr-eval``, which writes a table, ``results.{md,json,csv}``, one row per
episode (``episodes.csv``) and an episode plot per policy; and the same loop in Python
(:func:`rcdpr_agents.run_episode`), for your own metrics. Both run a trained policy in its
training configuration and the baselines on the same task and seeds::

    .venv/bin/python docs/tutorials/evaluate.py --policy policies/balance_mappo
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rcdpr_agents import baselines_for, make_baseline, run_episode
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_env.envs.core import TransportCore
from rcdpr_train.cli import eval_main


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/balance_mappo"))
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1000, help="first held-out seed")
    parser.add_argument("--out", type=Path, default=Path("results/tutorial_eval"))
    parser.add_argument("--max-steps", type=int, default=400, help="env steps (Python loop)")
    args = parser.parse_args(argv)

    trained = LearnedPolicy.load(args.policy)
    task = trained.task
    baselines = baselines_for(task)  # the baselines that run on this task

    # 1. rcdpr-eval: every baseline and the trained policy, side by side.
    policies = [arg for name in (*baselines, str(args.policy)) for arg in ("--policy", name)]
    code = eval_main(
        [*policies, "--task", task, "--episodes", str(args.episodes), "--seed", str(args.seed),
         "--out", str(args.out)]
    )  # fmt: skip
    if code != 0:
        return code

    # 2. The same comparison in Python: an episode per seed, the stats you choose.
    print(f"\n{'policy':>18} | mean reward | mean tension-balance cost")
    for name in (*baselines, "trained"):
        agent = trained if name == "trained" else make_baseline(name, task)
        overrides = dict(trained.env_overrides) if name == "trained" else {}
        core = TransportCore(task, **overrides)
        stats = [
            run_episode(core, agent, seed=args.seed + k, max_steps=args.max_steps)
            for k in range(args.episodes)
        ]
        core.close()
        reward = np.mean([s.total_reward for s in stats])
        cost = np.mean([s.tension_balance_cost for s in stats])
        print(f"{name:>18} | {reward:11.2f} | {cost:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Use the env from Ray RLlib: its multi-agent PPO, one policy shared by the drones.

:func:`rcdpr_env.integrations.rllib.register` registers the PettingZoo env with Ray
(``ParallelPettingZooEnv`` over ``rcdpr_env.parallel_env``) from a creator that Ray's
workers import, so fresh worker processes on any node can build it; ``env_config`` is the
env's keywords. RLlib pins gymnasium 1.2.2, so it runs in its own venv::

    make install-rllib
    .venv-rllib/bin/python docs/tutorials/rllib_ppo.py --iterations 5

``rcdpr-train`` trains with RLlib too (``engine: rllib``, e.g. ``configs/train/
balance_rllib.yaml``), with this repository's run folders, checkpoints, a centralised
critic and ``rcdpr-eval``; this script is RLlib's own API, for your own set-ups.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import ray
from ray.rllib.algorithms.ppo import PPOConfig

from rcdpr_env.integrations.rllib import register


def shared(agent_id: str, episode: Any, **kwargs: Any) -> str:
    """Every drone acts with the policy ``shared``."""
    return "shared"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--fragment", type=int, default=200, help="env steps per iteration")
    parser.add_argument("--episode-steps", type=int, default=200)
    args = parser.parse_args(argv)

    ray.init(num_cpus=2, include_dashboard=False)  # or ray.init(address=...) on a cluster
    try:
        config = (
            PPOConfig()
            .environment(
                register(),
                env_config={
                    "task": "balance",
                    "num_drones": args.drones,
                    "max_episode_steps": args.episode_steps,
                },
            )
            .framework("torch")
            .env_runners(num_env_runners=0, rollout_fragment_length=args.fragment)
            .multi_agent(
                policies={"shared"}, policy_mapping_fn=shared, count_steps_by="agent_steps"
            )
            .training(
                train_batch_size_per_learner=args.fragment * args.drones,
                minibatch_size=min(256, args.fragment * args.drones),
                num_epochs=2,
                lr=3e-4,
            )
            .debugging(seed=0)
        )
        algo = config.build_algo()
        for _ in range(args.iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            print(
                f"iteration {result['training_iteration']}: "
                f"episode return {runners.get('episode_return_mean', float('nan')):.2f}"
            )
        algo.stop()
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

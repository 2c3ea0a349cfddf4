"""Which domain-randomisation spreads leave the nominal strategies a task.

``randomize`` perturbs the physics (payload mass, centre of mass, inertia, cable lengths);
the controller keeps the nominal payload and plans with the true cable lengths. For each
parameter alone, eq. (29) (``fixed-frame``) on ``balance`` and shrink/bloom on
``formation`` run study seeds 30000-30009 (neither training, tuning nor evaluation seeds);
the script prints the fraction of episodes that run to the time limit and the most common
early ends. A spread is *safe* when every episode runs to the limit.

Usage: ``python benchmarks/randomization_ranges.py``
"""

from __future__ import annotations

from collections import Counter

from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import make_baseline
from rcdpr_env.envs.core import TransportCore

SEEDS = range(30000, 30010)
SPREADS = {
    "payload_mass": (0.05, 0.1, 0.2, 0.3),
    "payload_com": (0.005, 0.01, 0.02),
    "payload_inertia": (0.1, 0.2, 0.5),
    "cable_length": (0.002, 0.005, 0.01, 0.02, 0.05),
}


def whole_fraction(task: str, randomize: dict[str, float], baseline: str) -> tuple[float, str]:
    core = TransportCore(task, randomize=randomize)
    stats = [run_episode(core, make_baseline(baseline, task), seed) for seed in SEEDS]
    ends = Counter(s.termination_reason for s in stats if s.termination_reason)
    return sum(s.steps == 400 for s in stats) / len(stats), ", ".join(
        f"{reason}: {count}" for reason, count in ends.most_common(2)
    )


def main() -> None:
    print("| task | baseline | randomize | whole episodes | early ends |")
    print("|---|---|---|---|---|")
    for task, baseline in (("balance", "fixed-frame"), ("formation", "shrink-bloom")):
        fraction, ends = whole_fraction(task, {}, baseline)
        print(f"| {task} | {baseline} | none | {fraction:.0%} | {ends} |")
        for key, values in SPREADS.items():
            for value in values:
                fraction, ends = whole_fraction(task, {key: value}, baseline)
                print(f"| {task} | {baseline} | {key} ±{value:g} | {fraction:.0%} | {ends} |")


if __name__ == "__main__":
    main()

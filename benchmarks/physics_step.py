"""Convergence study of the physics step: which ``timing.physics_dt`` the model needs.

For physics steps from 0.5 ms up to the control period (10 ms), one run measures
(compiled backend):

* the paper's three scenarios: payload tracking RMS, minimum measured tension, RMS of
  measured minus commanded tension, largest drift of a cable direction in the payload
  frame, and whether the run stayed stable;
* the env's baselines on every task (eq. 29 ``fixed-frame``, ``shrink-bloom``,
  ``greedy``) on study seeds 20000-20002 (neither training, tuning nor evaluation
  seeds): tension-balance cost and episode length (formation error on ``formation``);
* random actions (uniform in the action box) on every task, 3 episodes each: any
  ``unstable`` end counts as a failure;
* the Gymnasium env step at m = 8 on ``balance`` (random actions × 0.2).

Each metric is printed beside its relative change from the 0.5 ms reference; a step
passes when every metric is within 5 % of the reference (or, for metrics near zero, within
5 % of the reference's scale), every baseline keeps the outcome it has at the reference
(whole episodes or an early end: the step at which a failing baseline fails is not a
measure of accuracy) and nothing went unstable. The greedy optimiser's numbers are
printed but left out of the verdict: it follows the gradient of a predicted cost, so its
trajectory, and its cost, change with any perturbation, and not monotonically in the
step (measured: −12 % at 1 ms, −5 % at 2 ms, −4 % at 5 ms, −11 % at 10 ms on
``balance``). The steps measured go up to ``rcdpr_env.config.MAX_PHYSICS_DT``, the
largest step the validator admits, set from this study.

Usage: ``python benchmarks/physics_step.py [--steps-ms 0.5 1 2 5 10] [--quick]``
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import rcdpr_env
import rcdpr_env.config as config
from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import make_baseline
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.sim.scenario import load_scenario, run_scenario, scenario_metrics

SCENARIOS = ("paper_sim1", "paper_sim2", "paper_experiment")
TASKS = ("balance", "formation", "gap")
BASELINES = ("fixed-frame", "shrink-bloom", "greedy")
SEEDS = (20000, 20001, 20002)
TOLERANCE = 0.05


def scenario_row(name: str, dt: float, duration: float | None) -> dict[str, float]:
    scenario = load_scenario(name, [f"timing.physics_dt={dt}"], duration)
    m = scenario_metrics(run_scenario(scenario))
    return {
        "tracking_rms_cm": m["payload_pos_rms_cm"],
        "min_tension_N": m["tension_meas_min"],
        "meas_cmd_rms_N": m["tension_meas_cmd_rms"],
        "cable_drift_deg": m["cable_dir_drift_max_deg"],
        "stable": m["stable"],
    }


def task_rows(task: str, dt: float, seeds: tuple[int, ...]) -> dict[str, float]:
    overrides = {"system_overrides": [f"timing.physics_dt={dt}"]}
    out: dict[str, float] = {}
    for name in BASELINES:
        core = TransportCore(task, **overrides)
        stats = [run_episode(core, make_baseline(name, task), seed) for seed in seeds]
        out[f"{name}_cost"] = float(np.mean([s.tension_balance_cost for s in stats]))
        out[f"{name}_steps"] = float(np.mean([s.steps for s in stats]))
        if task == "formation":
            out[f"{name}_formation_m"] = float(np.mean([s.mean_formation_error for s in stats]))
    core = TransportCore(task, **overrides)
    unstable = 0
    for seed in seeds:
        rng = np.random.default_rng(seed)
        core.reset(rng)
        for _ in range(400):
            outcome = core.step(rng.uniform(-1.0, 1.0, (core.num_agents, 2)))
            if outcome.terminated:
                unstable += int(outcome.info["termination_code"] == 1)
                break
    out["random_unstable"] = float(unstable)
    return out


def env_step_ms(dt: float, steps: int) -> float:
    env = gym.make(rcdpr_env.ENV_ID, task="balance", system_overrides=[f"timing.physics_dt={dt}"])
    env.action_space.seed(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
        if terminated or truncated:
            env.reset()
    return 1e3 * (time.perf_counter() - start) / steps


def within(value: float, reference: float, scale: float) -> bool:
    """Within TOLERANCE of the reference, relative to max(|reference|, scale)."""
    return abs(value - reference) <= TOLERANCE * max(abs(reference), scale)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps-ms", type=float, nargs="+", default=[0.5, 1, 2, 5, 10])
    parser.add_argument("--quick", action="store_true", help="short scenarios, one seed")
    args = parser.parse_args()
    duration, seeds = (5.0, SEEDS[:1]) if args.quick else (None, SEEDS)
    results: dict[float, dict[str, float]] = {}
    if max(args.steps_ms) > 1e3 * config.MAX_PHYSICS_DT:
        parser.error(f"steps above MAX_PHYSICS_DT = {config.MAX_PHYSICS_DT} s are refused")
    for dt_ms in args.steps_ms:
        dt = dt_ms / 1000.0
        start = time.perf_counter()
        row: dict[str, float] = {}
        for name in SCENARIOS:
            for key, value in scenario_row(name, dt, duration).items():
                row[f"{name}.{key}"] = value
        for task in TASKS:
            for key, value in task_rows(task, dt, seeds).items():
                row[f"{task}.{key}"] = value
        row["env_step_ms"] = env_step_ms(dt, 200)
        results[dt_ms] = row
        print(f"physics_dt {dt_ms:g} ms measured in {time.perf_counter() - start:.0f} s")
    print_table(results)


def judge(key: str, value: float, ref: float) -> tuple[str, bool | None]:
    """The table cell of one metric against the reference, and whether it passes (None:
    reported, not judged)."""
    change = f"{100 * (value - ref) / ref:+.1f}%" if ref else "–"
    if key == "env_step_ms":
        return f"{value:.2f} ({value / ref:.2f}x)", None
    if ".greedy_" in key:  # chaotic: reported, not judged (module docstring)
        return f"{value:.4g} ({change}) ·", None
    # Scales for metrics whose reference may be near zero: costs ~0.1, steps 400, etc.
    scales = {"cost": 0.05, "formation_m": 0.01, "drift_deg": 0.5, "rms_N": 0.01}
    scale = next((s for suffix, s in scales.items() if key.endswith(suffix)), 0.0)
    if key.endswith("steps"):  # the same outcome: whole episodes, or not
        ok = (value == 400) == (ref == 400)
    elif key.endswith("stable"):  # "stable" and "random_unstable"
        ok = value == (0 if key.endswith("unstable") else 1)
    else:
        ok = within(value, ref, scale)
    return f"{value:.4g} ({change}){'' if ok else ' ✗'}", ok


def print_table(results: dict[float, dict[str, float]]) -> None:
    """Every metric against the smallest step's, and which steps pass."""
    reference = results[min(results)]
    header = ["metric", *(f"{dt:g} ms" for dt in results)]
    print("\n| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    verdict = dict.fromkeys(results, True)
    for key in reference:
        cells = []
        for dt, row in results.items():
            cell, ok = judge(key, row[key], reference[key])
            cells.append(cell)
            verdict[dt] &= ok is not False
        print(f"| {key} | " + " | ".join(cells) + " |")
    print("\n✗: outside 5 % of the reference; ·: greedy, not judged")
    print("passes (every judged metric within 5 % of the 0.5 ms reference, nothing unstable):")
    for dt, ok in verdict.items():
        print(f"  {dt:g} ms: {'yes' if ok else 'no'}")
    passing = [dt for dt, ok in verdict.items() if ok]
    if passing:
        print(f"largest passing physics step: {max(passing):g} ms")


if __name__ == "__main__":
    main()

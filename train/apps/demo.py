"""``make demo``: train briefly, evaluate against the baselines, reproduce the paper.

1. trains a short shared-policy PPO run (``configs/train/demo.yaml``) into
   ``OUT/demo_run`` (replaced on every run, so the demo is idempotent);
2. evaluates it against every baseline on held-out seeds of the balance task:
   ``OUT/eval/results.{md,json,csv}``, an episode plot per policy and a video of the
   trained policy's first episode;
3. reproduces the paper's three scenarios: ``OUT/NAME/{timeseries.npz, metrics.json,
   *.png}`` and ``OUT/paper_sim1/paper_sim1.mp4``;
4. writes both tables into ``OUT/results.md``, with the verdict: does the policy
   trained in these few minutes beat eq. (29) (the ``fixed-frame`` baseline) on both
   the episode reward and the tension-balance cost?
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

SCENARIOS = ("paper_sim1", "paper_sim2", "paper_experiment")
EVAL_EPISODES = 3
EVAL_SEED = 1000
TABLE_KEYS = (
    ("payload_task_pos_rms_cm", "task pos RMS (cm)"),
    ("payload_rot_rms_deg", "rot RMS (deg)"),
    ("tension_cmd_min", "t_cmd min (N)"),
    ("tension_cmd_max", "t_cmd max (N)"),
    ("tension_no_td_min", "λ=0 min (N)"),
    ("tension_meas_min", "t_meas min (N)"),
    ("tension_meas_cmd_rms", "meas−cmd RMS (N)"),
    ("max_cables_at_t_min", "max at t_min"),
    ("cable_dir_drift_max_deg", "cable drift in L (deg)"),
    ("formation_radius_min", "radius min (m)"),
)


def metrics_table(results: dict[str, dict[str, float]]) -> str:
    """Markdown table, one row per scenario."""
    header = "| scenario | " + " | ".join(label for _, label in TABLE_KEYS) + " |"
    rule = "|---" * (len(TABLE_KEYS) + 1) + "|"
    rows = [
        f"| {name} | " + " | ".join(f"{m[key]:.3g}" for key, _ in TABLE_KEYS) + " |"
        for name, m in results.items()
    ]
    return "\n".join([header, rule, *rows]) + "\n"


def verdict(results_json: Path, learned: str, reference: str = "fixed-frame") -> str:
    """One sentence: whether ``learned`` beats ``reference`` on reward and tension cost."""
    policies = json.loads(results_json.read_text())["policies"]
    mine, ref = policies[learned], policies[reference]
    reward = (mine["episode_reward_mean"], ref["episode_reward_mean"])
    cost = (mine["tension_balance_cost_mean"], ref["tension_balance_cost_mean"])
    ends = mine["terminations"]
    beats = reward[0] > reward[1] and cost[0] < cost[1] and set(ends) == {"time_limit"}
    return (
        f"the demo policy {'beats' if beats else 'does NOT beat'} eq. (29) ({reference}): "
        f"episode reward {reward[0]:.1f} vs {reward[1]:.1f}, tension-balance cost "
        f"{cost[0]:.3f} vs {cost[1]:.3f}, episode ends {ends}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo into ``--out`` (default ``results``)."""
    parser = argparse.ArgumentParser(prog="python -m rcdpr_train.apps.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results"))
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import shutil

    from rcdpr_agents.baselines import baselines_for
    from rcdpr_train.apps.reproduce import reproduce
    from rcdpr_train.config import load_train_config
    from rcdpr_train.engines.ppo import train
    from rcdpr_train.report.evaluate import run_evaluation

    run_dir = args.out / "demo_run"
    shutil.rmtree(run_dir, ignore_errors=True)
    print("[demo] training PPO (configs/train/demo.yaml) ...", flush=True)
    config = load_train_config("demo")
    train(config, run_dir, progress_bar=False)
    print("[demo] evaluating against the baselines ...", flush=True)
    eval_table = run_evaluation(
        [*baselines_for(config.task), str(run_dir)],
        config.task,
        {},
        EVAL_EPISODES,
        EVAL_SEED,
        args.out / "eval",
        video=[run_dir.name],
    )
    outcome = verdict(args.out / "eval" / "results.json", run_dir.name)
    print(f"[demo] {outcome}", flush=True)
    results = {}
    for name in SCENARIOS:
        print(f"[demo] reproducing {name} ...", flush=True)
        results[name] = reproduce(name, args.out / name, video=name == "paper_sim1")
    paper_table = metrics_table(results)
    (args.out / "results.md").write_text(
        f"# rcdpr-env demo\n\n## Balance task: trained policy vs baselines "
        f"({EVAL_EPISODES} episodes, seeds {EVAL_SEED}+)\n\n{eval_table}\n"
        f"Verdict: {outcome}.\n\n"
        f"## Paper reproduction (rcdpr-reproduce)\n\n{paper_table}"
    )
    print(eval_table)
    print(paper_table)
    print(
        f"[demo] wrote {args.out}/results.md, {args.out}/eval/ (plots, video) and the "
        f"paper reproduction per scenario (video {args.out}/paper_sim1/paper_sim1.mp4)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``make demo``: the most end-to-end run that exists so far.

Reproduces the paper's three scenarios on MuJoCo (closed loop with tension
distribution), writes per-scenario time series, metrics and plots under
``--out``, a video of ``paper_sim1``, and a Markdown table of the metrics.
Training and evaluation against the baselines join it with the environment issues.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

SCENARIOS = ("paper_sim1", "paper_sim2", "paper_experiment")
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo into ``--out`` (default ``results``)."""
    parser = argparse.ArgumentParser(prog="python -m train.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results"))
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from train.reproduce import reproduce

    results = {}
    for name in SCENARIOS:
        print(f"[demo] {name} ...", flush=True)
        results[name] = reproduce(name, args.out / name, video=name == "paper_sim1")
    table = metrics_table(results)
    (args.out / "results.md").write_text("# Paper reproduction (rcdpr-reproduce)\n\n" + table)
    print(table)
    print(
        f"[demo] wrote {args.out}/results.md, plots and timeseries per scenario, "
        f"video {args.out}/paper_sim1/paper_sim1.mp4"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

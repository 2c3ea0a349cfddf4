"""Console scripts. ``rcdpr-reproduce SCENARIO --out DIR [--video]`` for now."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from rcdpr_env.config import ConfigError


def reproduce_main(argv: Sequence[str] | None = None) -> int:
    """Run one or more paper scenarios and write their time series, metrics and plots."""
    parser = argparse.ArgumentParser(
        prog="rcdpr-reproduce",
        description="Reproduce the paper's scenarios (configs/scenarios/NAME.yaml) on MuJoCo.",
    )
    parser.add_argument(
        "scenarios", nargs="+", help="scenario names, e.g. paper_sim1 paper_sim2 paper_experiment"
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--video", action="store_true", help="also render an MP4 (EGL)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="run for this many seconds instead of the scenario's duration",
    )
    parser.add_argument(
        "-o",
        "--override",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="system config override, e.g. -o tension.solver=dual_newton",
    )
    args = parser.parse_args(argv)
    if args.video:
        # Headless by default; must be set before MuJoCo is first imported.
        os.environ.setdefault("MUJOCO_GL", "egl")
    from train.reproduce import reproduce

    for name in args.scenarios:
        out_dir = args.out if len(args.scenarios) == 1 else args.out / name
        try:
            metrics = reproduce(
                name,
                out_dir,
                video=args.video,
                overrides=tuple(args.override),
                duration=args.duration,
            )
        except (ConfigError, FileNotFoundError, ValueError) as err:
            print(f"rcdpr-reproduce: {name}: {err}", file=sys.stderr)
            return 2
        summary = ", ".join(
            f"{k}={v:.4g}"
            for k, v in metrics.items()
            if k
            in (
                "payload_task_pos_rms_cm",
                "payload_rot_rms_deg",
                "tension_cmd_min",
                "tension_no_td_min",
                "tension_meas_min",
            )
        )
        print(f"{name}: wrote {out_dir} ({summary})")
    return 0


if __name__ == "__main__":
    sys.exit(reproduce_main())

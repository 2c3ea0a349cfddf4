"""Reproduce the paper's scenarios: run, save ``timeseries.npz`` and ``metrics.json``, plot.

Used by the ``rcdpr-reproduce`` console script and by ``make demo``.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.loop import ClosedLoop, TickOutput
from rcdpr_env.sim.scenario import load_scenario, run_scenario, scenario_metrics

VIDEO_FPS = 25.0


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Write through a temporary file in the same folder, then rename (no torn files)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def reproduce(
    scenario_name: str,
    out_dir: Path,
    video: bool = False,
    overrides: tuple[str, ...] = (),
    duration: float | None = None,
) -> dict[str, float]:
    """Run ``scenario_name`` and write its files into ``out_dir``; return the metrics."""
    from rcdpr_train.plots import plot_paper_figures

    scenario = load_scenario(scenario_name, overrides, duration)
    out_dir.mkdir(parents=True, exist_ok=True)
    frames: list[Array] = []
    on_tick = None
    if video:
        from rcdpr_env.sim.render import FrameRenderer

        renderer: FrameRenderer | None = None
        every = max(1, round(1.0 / (VIDEO_FPS * scenario.system.timing.control_dt)))
        tension = scenario.system.tension

        def on_tick(loop: ClosedLoop, out: TickOutput) -> None:
            nonlocal renderer
            if renderer is None:
                renderer = FrameRenderer(loop.sim.model)
            if len(frames) * every <= round(out.time / scenario.system.timing.control_dt):
                frames.append(
                    renderer.render(loop.sim.data, out.tension_meas, tension.t_min, tension.t_max)
                )

    ts = run_scenario(scenario, on_tick)
    metrics = scenario_metrics(ts)
    atomic_write(out_dir / "timeseries.npz", lambda fh: np.savez_compressed(fh, **ts))  # type: ignore[arg-type]
    atomic_write(
        out_dir / "metrics.json",
        lambda fh: fh.write((json.dumps(metrics, indent=2) + "\n").encode()),
    )
    plot_paper_figures(ts, out_dir, scenario.name)
    if video and frames:
        from rcdpr_env.sim.render import write_video

        write_video(frames, out_dir / f"{scenario.name}.mp4", VIDEO_FPS)
    return metrics

"""Reproduce the paper's scenarios: run, save ``timeseries.npz`` and ``metrics.json``, plot.

Used by the ``rcdpr-reproduce`` console script and by ``make demo``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.sim.loop import ClosedLoop, TickOutput
from rcdpr_env.sim.scenario import load_scenario, run_scenario, scenario_metrics
from rcdpr_train.checkpoints import atomic_write, atomic_write_text

VIDEO_FPS = 25.0


def _save_npz(path: Path, arrays: dict[str, Array]) -> None:
    """``np.savez_compressed`` into ``path`` itself (given a name, numpy adds ``.npz``)."""
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]


def reproduce(
    scenario_name: str,
    out_dir: Path,
    video: bool = False,
    overrides: tuple[str, ...] = (),
    duration: float | None = None,
) -> dict[str, float]:
    """Run ``scenario_name`` and write its files into ``out_dir``; return the metrics."""
    from rcdpr_train.report.plots import plot_paper_figures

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
    atomic_write(out_dir / "timeseries.npz", lambda path: _save_npz(path, ts))
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    plot_paper_figures(ts, out_dir, scenario.name)
    if video and frames:
        from rcdpr_env.sim.render import write_video

        write_video(frames, out_dir / f"{scenario.name}.mp4", VIDEO_FPS)
    return metrics

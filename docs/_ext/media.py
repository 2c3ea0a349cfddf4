"""The documentation's pictures that the project renders itself (``make docs-media``).

* ``clips``: ``docs/media/TASK.gif`` for every registered task, the first seconds of an
  episode of its shipped policy (the last of ``SHIPPED`` or ``ROBUST_SHIPPED`` in
  ``rcdpr_docs.py``) or, where
  none is shipped, of a baseline (:data:`CLIP_BASELINES`), rendered by the env's ``rgb_array`` mode
  (the tracking camera, cables coloured by tension), with ``TASK.json`` beside it (what
  the clip shows, for its page's caption).
* ``teleop``: ``docs/figures/teleop.png``, ``rcdpr-teleop`` in MuJoCo's viewer under Xvfb:
  xdotool switches to shrink/bloom and raises its rate, then the window is grabbed (needs
  Debian's ``xvfb`` and ``xdotool``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rcdpr_docs import (
    EVAL_SEED,
    MEDIA_DIR,
    ROBUST_SEED,
    ROBUST_SHIPPED,
    ROBUST_TASKS,
    ROOT,
    SHIPPED,
)

CLIP_SECONDS = 10.0  # of simulated time
CLIP_EVERY = 3  # env steps per frame: 20 Hz / 3, played at the same speed
CLIP_CROP = (40, 20, 600, 380)  # of the 640 x 480 frame: the team, less of the floor
CLIP_SIZE = (336, 216)
CLIP_COLOURS = 64
MAX_CLIP_BYTES = 1_000_000


CLIP_BASELINES = ("fixed-frame", "tension-feedback", "radius-feedback", "shrink-bloom")
"""Where a task has no shipped policy: the first of these that runs on it and keeps the
whole clip on one of the held-out seeds (the paper's eq. (29) first)."""

CLIP_TRIES = 5
"""How many held-out seeds, from the first, a baseline's clip may try."""


def first_held_out_seed(task: str) -> int:
    """The first of ``task``'s evaluation seeds (the robust-transport tasks have their own)."""
    return ROBUST_SEED if task in ROBUST_TASKS else EVAL_SEED


def clip_policy(task: str, steps: int) -> tuple[str, Any, dict[str, Any], int]:
    """``(label, policy, env overrides, seed)`` of the clip of ``task``: its shipped policy,
    else the baselines of :data:`CLIP_BASELINES` that run on it, in that order; the first of
    them, on the first of the task's held-out seeds (of the first :data:`CLIP_TRIES`), that
    keeps ``steps`` env steps (the last tried if none does); the label says what was tried."""
    from rcdpr_agents.base import Policy, run_episode
    from rcdpr_agents.baselines import baselines_for, make_baseline
    from rcdpr_agents.learned import LearnedPolicy
    from rcdpr_env.envs.core import TransportCore

    candidates: list[tuple[str, Policy, dict[str, Any]]] = []
    shipped = {**SHIPPED, **ROBUST_SHIPPED}
    if task in shipped:
        folder = ROOT / shipped[task][-1]
        learned = LearnedPolicy.load(folder)
        candidates.append((f"the shipped policy `{folder.name}`", learned, learned.env_overrides))
        tried = " (on the first of seeds {} where it keeps the whole clip)"
    else:
        names = [name for name in CLIP_BASELINES if name in baselines_for(task)]
        for name in names:
            what = "eq. (29), the controller alone" if name == "fixed-frame" else "the baseline"
            candidates.append((f"{what} (`{name}`", make_baseline(name, task), {}))
        tried = f"; the first of {', '.join(names)} to keep the whole clip"
        tried += " on the first of seeds {})"
    first = first_held_out_seed(task)
    seeds = range(first, first + CLIP_TRIES)
    for seed, choice in itertools.product(seeds, candidates):
        core = TransportCore(task, **choice[2])
        stats = run_episode(core, choice[1], seed=seed, max_steps=steps)
        core.close()
        if stats.termination_reason is None:
            break
    label, policy, overrides = choice
    label += tried.format(f"{seeds[0]}–{seeds[-1]}")
    return label, policy, dict(overrides), seed


def render_clip(task: str) -> Path:
    """Render ``task``'s clip into ``docs/media`` and return its path."""
    from PIL import Image

    from rcdpr_agents.base import run_episode
    from rcdpr_env.envs.core import TransportCore

    probe = TransportCore(task)
    steps = round(CLIP_SECONDS / probe.step_dt)
    probe.close()
    label, policy, overrides, seed = clip_policy(task, steps)
    core = TransportCore(task, render_mode="rgb_array", **overrides)
    frames: list[Image.Image] = []
    stepped = [0]

    def film(core: TransportCore, actions: Any, outcome: Any) -> None:
        stepped[0] += 1
        if stepped[0] % CLIP_EVERY == 1:
            frame = Image.fromarray(np.asarray(core.render()))
            frames.append(frame.crop(CLIP_CROP).resize(CLIP_SIZE, Image.Resampling.LANCZOS))

    stats = run_episode(core, policy, seed=seed, max_steps=steps, on_step=film)
    core.close()
    palette = frames[len(frames) // 2].quantize(CLIP_COLOURS, method=Image.Quantize.MEDIANCUT)
    indexed = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    MEDIA_DIR.mkdir(exist_ok=True)
    gif = MEDIA_DIR / f"{task}.gif"
    indexed[0].save(
        gif,
        save_all=True,
        append_images=indexed[1:],
        duration=round(1000 * CLIP_EVERY * core.step_dt),
        loop=0,
        optimize=True,
    )
    size = gif.stat().st_size
    if size > MAX_CLIP_BYTES:
        raise SystemExit(f"{gif} is {size} bytes, over {MAX_CLIP_BYTES}: shorten the clip")
    ended = f"ended: {stats.termination_reason}" if stats.termination_reason else "no early end"
    caption = (
        f"`{task}`, seed {seed}: {label}; the first {stats.steps * core.step_dt:g} s "
        f"({ended}), cables coloured by tension (blue low, red high). `make docs-media` "
        "renders it."
    )
    about = {"caption": caption, "policy": label, "seed": seed, "steps": stats.steps}
    (MEDIA_DIR / f"{task}.json").write_text(json.dumps(about, indent=2) + "\n")
    print(f"{gif.relative_to(ROOT)}: {len(frames)} frames, {size} bytes")
    return gif


def _xdotool(display: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "DISPLAY": display}
    return subprocess.run(
        ["xdotool", *args], env=env, capture_output=True, text=True, timeout=60, check=False
    )


def teleop_screenshot(out: Path) -> None:
    """``rcdpr-teleop`` under a fresh Xvfb: shrink/bloom at +0.15 rad/s, then a grab of
    its window (the HUD with the active policy, the tensions and the key table)."""
    from PIL import ImageGrab

    number = next(n for n in range(90, 140) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    display = f":{number}"
    server = subprocess.Popen(
        # The viewer opens at 2/3 of the screen: 1024 x 768, wide enough for its key table.
        ["Xvfb", display, "-screen", "0", "1536x1152x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while not Path(f"/tmp/.X11-unix/X{number}").exists():
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit("Xvfb did not start")
            time.sleep(0.1)
        with tempfile.TemporaryDirectory() as tmp:
            env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
            command = [sys.executable, "-m", "rcdpr_train.apps.teleop", "--duration", "30"]
            command += ["--wait-for-key", "--record", tmp]
            proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, text=True)
            try:
                window = _focus(display)
                for key in ("Right", "3", "equal", "equal", "equal"):
                    _xdotool(display, "key", key)
                    time.sleep(0.5)
                time.sleep(15.0)  # the team shrinks while the payload moves
                geometry = _xdotool(display, "getwindowgeometry", "--shell", window).stdout
                box = dict(line.split("=") for line in geometry.split())
                x, y = int(box["X"]), int(box["Y"])
                w, h = int(box["WIDTH"]), int(box["HEIGHT"])
                shot = ImageGrab.grab(xdisplay=display).crop((x, y, x + w, y + h))
            finally:
                proc.kill()
                proc.wait(timeout=30)
    finally:
        server.terminate()
        server.wait(timeout=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    shot.convert("RGB").save(out, optimize=True)
    print(f"{out.relative_to(ROOT)}: {shot.size[0]} x {shot.size[1]}")


def _focus(display: str, timeout: float = 120.0) -> str:
    """The id of MuJoCo's viewer window once it is mapped and has the focus."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = _xdotool(display, "search", "--onlyvisible", "--name", "MuJoCo")
        window = found.stdout.split()[0] if found.returncode == 0 and found.stdout else None
        if window and _xdotool(display, "windowfocus", "--sync", window).returncode == 0:
            return window
        time.sleep(0.2)
    raise SystemExit("no viewer window came up")


def main(argv: Sequence[str] | None = None) -> int:
    from rcdpr_env.envs.scenes import task_names

    parser = argparse.ArgumentParser(prog="docs/_ext/media.py", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    clips = sub.add_parser("clips", help="docs/media/TASK.gif for every task")
    clips.add_argument("tasks", nargs="*", default=None)
    sub.add_parser("teleop", help="docs/figures/teleop.png")
    args = parser.parse_args(argv)
    if args.command == "clips":
        for task in args.tasks or task_names():
            render_clip(task)
    else:
        teleop_screenshot(ROOT / "docs" / "figures" / "teleop.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

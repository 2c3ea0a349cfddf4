"""Rendering without ``MUJOCO_GL`` and without a display: a headless backend or one clear
error, never an aborted process (MuJoCo's default GLFW backend aborts on a second try)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux GL backends")

RENDER_TWICE = """
import gymnasium, rcdpr_env
env = gymnasium.make("rcdpr_env/CableTransport-v0", render_mode="rgb_array")
env.reset(seed=0)
for _ in range(2):
    try:
        frame = env.render()
        print("frame", frame.shape, int(frame.max()))
    except RuntimeError as err:
        print("refused:", err)
"""


def _run(code: str) -> subprocess.CompletedProcess[str]:
    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    }
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )


def test_importing_the_package_first_picks_a_headless_backend() -> None:
    done = _run(RENDER_TWICE)
    assert done.returncode == 0, done.stderr
    frames = [line.split() for line in done.stdout.splitlines() if line.startswith("frame")]
    assert len(frames) == 2, done.stdout
    for _, *shape, brightest in frames:
        assert " ".join(shape) == "(480, 640, 3)" and int(brightest) > 0  # a real picture


def test_mujoco_imported_first_gets_one_clear_error_twice() -> None:
    done = _run("import mujoco\n" + RENDER_TWICE)
    assert done.returncode == 0, done.stderr  # not 134 (abort)
    refused = [line for line in done.stdout.splitlines() if line.startswith("refused:")]
    assert len(refused) == 2 and "MUJOCO_GL=egl" in refused[0], done.stdout

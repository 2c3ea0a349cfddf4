"""``rcdpr-teleop`` in MuJoCo's viewer on a real X server (Xvfb), driven by synthetic key
presses (xdotool): the payload moves as commanded, a policy switch takes effect, the HUD
is on screen, and the recorded session replays bit for bit.

Needs Debian's ``xvfb`` and ``xdotool`` (``.ci/run`` installs them and sets
``RCDPR_REQUIRE_X=1``, which turns their absence into a failure instead of a skip).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

# One pytest-xdist worker runs this module's tests (`make test` passes --dist loadgroup):
# one Xvfb for both, so no two workers take the same free display number below.
pytestmark = pytest.mark.xdist_group("x_display")

TOOLS = ("Xvfb", "xdotool")
if not all(shutil.which(tool) for tool in TOOLS):
    if os.environ.get("RCDPR_REQUIRE_X") == "1":
        raise RuntimeError(f"RCDPR_REQUIRE_X=1 but {TOOLS} are not all installed")
    pytest.skip(f"needs {' and '.join(TOOLS)} (apt install xvfb xdotool)", allow_module_level=True)


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """A fresh Xvfb server on the first free display number from :90."""
    number = next(n for n in range(90, 140) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    socket = Path(f"/tmp/.X11-unix/X{number}")
    deadline = time.monotonic() + 20
    while not socket.exists():
        assert server.poll() is None and time.monotonic() < deadline, "Xvfb did not start"
        time.sleep(0.1)
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


def xdotool(display: str, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["xdotool", *args],
        env={**os.environ, "DISPLAY": display},
        capture_output=True,
        text=True,
        timeout=60,
        check=check,
    )


def focus_viewer(display: str, timeout: float = 60.0) -> None:
    """Give MuJoCo's viewer window the keyboard focus.

    The window exists (and has its name) a moment before it is mapped, and focusing an
    unmapped window is an X error: wait for a viewable window and retry the focus until
    it takes, within ``timeout``.
    """
    deadline = time.monotonic() + timeout
    while True:
        found = xdotool(
            display, "search", "--onlyvisible", "--name", "MuJoCo", "windowfocus", "--sync",
            check=False,
        )  # fmt: skip
        if found.returncode == 0:
            return
        assert time.monotonic() < deadline, f"no focusable viewer window: {found.stderr}"
        time.sleep(0.2)


def teleop(display: str, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
    return subprocess.Popen(
        [sys.executable, "-m", "rcdpr_train.apps.teleop", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def test_fly_switch_policy_see_the_hud_record_and_replay(display: str, tmp_path: Path) -> None:
    from PIL import ImageGrab

    out = tmp_path / "session"
    # --wait-for-key: the session holds until the first key, so a window that takes the
    # focus late (a loaded machine) costs no flight time.
    proc = teleop(display, "--duration", "10", "--record", str(out), "--wait-for-key")
    try:
        focus_viewer(display)
        time.sleep(1.0)
        xdotool(display, "key", "Right")
        time.sleep(2.0)
        xdotool(display, "key", "3", "equal")
        time.sleep(1.5)
        shot = np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))
        stdout, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, stdout

    record = json.loads((out / "session.json").read_text())
    events = [event for _, event in record["events"]]
    assert events == ["move +x", "policy shrink-bloom", "alpha +"]
    ts = dict(np.load(out / "timeseries.npz"))
    assert np.all(ts["episode"] == 0)  # the whole session in one episode
    press, switch = (step for step, _ in record["events"][:2])
    assert press == 0  # the first key started the simulation
    steps = len(ts["episode"])
    assert switch < steps - 100, f"the keys came at steps {press}, {switch} of {steps}: too late"
    start = ts["payload_pos"][0]  # after step 1: the joypad's delay, nothing moved yet
    moved = ts["payload_pos"][-1] - start
    assert moved[0] == pytest.approx(0.2 * 0.5, rel=0.15)  # speed × hold
    assert np.abs(moved[1:]).max() < 3e-3
    radius = ts["formation_radius"]
    assert radius[-1] < radius[switch - 1] - 0.03  # alpha +0.05: the team shrinks

    # The HUD: white text on its dark box in the window's top-left corner (the sky and
    # the floor behind it hold no white).
    corner = shot[:420, :620]
    white = np.all(corner > 200, axis=-1).sum()
    assert white > 2000, white

    replayed = tmp_path / "replayed"
    done = subprocess.run(
        [sys.executable, "-m", "rcdpr_train.apps.teleop", "--replay", str(out / "session.json"),
         "--record", str(replayed)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    again = dict(np.load(replayed / "timeseries.npz"))
    for key in ts:
        np.testing.assert_array_equal(ts[key], again[key], err_msg=key)


def test_video_has_a_frame_per_env_step(display: str, tmp_path: Path) -> None:
    """``--video``: the track camera's frames (software rendering here: a short flight)."""
    import imageio.v2 as imageio

    proc = teleop(display, "--duration", "1.5", "--record", str(tmp_path), "--video")
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout
    steps = json.loads((tmp_path / "session.json").read_text())["steps"]
    with imageio.get_reader(tmp_path / "teleop.mp4") as reader:
        frames = [frame for frame in reader]  # not list(): the reader's len is inf
    assert len(frames) == steps == 30
    assert np.std(frames[-1]) > 5  # a picture, not a blank

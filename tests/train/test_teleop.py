"""Teleoperation without a window: the keyboard pilot, live policy switches, episodes that
start over, the recording and its replay (:mod:`rcdpr_train.apps.teleop`)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rcdpr_agents.baselines import BASELINES
from rcdpr_train.apps.teleop import (
    KEY_BACKSPACE,
    KEY_DOWN,
    KEY_EQUAL,
    KEY_PAGE_DOWN,
    KEY_PAGE_UP,
    KEY_RIGHT,
    KEY_SPACE,
    POLICIES,
    KeyboardPilot,
    TeleopSession,
    TeleopSettings,
    key_event,
    replay,
    tension_bar,
)
from rcdpr_train.report.plots import plot_paper_figures

REPO = Path(__file__).resolve().parents[2]


def run(session: TeleopSession, steps: int) -> None:
    for _ in range(steps):
        session.step()


def payload(session: TeleopSession) -> np.ndarray:
    assert session.core.last is not None
    return session.core.last.payload.position.copy()


def test_keys_name_their_events() -> None:
    assert key_event(KEY_RIGHT) == "move +x" and key_event(KEY_DOWN) == "move -y"
    last = ord("1") + len(POLICIES) - 1  # the baselines but open-loop, then learned
    assert len(POLICIES) == len(BASELINES)
    assert key_event(ord("1")) == "policy zero" and key_event(last) == "policy learned"
    assert key_event(KEY_SPACE) == "stop" and key_event(last + 1) is None
    assert key_event(ord("a")) is None


def test_pilot_commands_from_the_press_on_for_the_hold() -> None:
    """Causal (nothing before the press), added over directions, extended by a repeat,
    cut by stop."""
    pilot = KeyboardPilot(speed=0.2, hold=0.5)
    pilot.press((1.0, 0.0, 0.0), 1.0)
    assert np.array_equal(pilot.command(0.99), np.zeros(3))
    np.testing.assert_allclose(pilot.command(1.2), [0.2, 0, 0])
    pilot.press((0.0, 1.0, 0.0), 1.2)
    np.testing.assert_allclose(pilot.command(1.3), [0.2, 0.2, 0])
    assert pilot.command(1.5)[0] == 0.0  # the x press ran out
    pilot.press((0.0, 1.0, 0.0), 1.6)  # repeat: extends from the first press
    np.testing.assert_allclose(pilot.command(2.05), [0, 0.2, 0])
    pilot.stop(2.06)
    assert np.array_equal(pilot.command(2.07), np.zeros(3))
    with pytest.raises(ValueError, match="speed and hold"):
        KeyboardPilot(0.0, 0.5)


MOVES = [(KEY_RIGHT, 0, 1), (KEY_DOWN, 1, -1), (KEY_PAGE_UP, 2, 1)]


@pytest.mark.parametrize(("key", "axis", "sign"), MOVES)
def test_a_key_press_moves_the_payload_speed_times_hold(key: int, axis: int, sign: int) -> None:
    """One press: the joypad filter's gain is one, so the payload ends up speed × hold
    further along the key's direction (to within the 20 Hz sampling of the command), and
    stays put across."""
    session = TeleopSession(TeleopSettings(speed=0.2, hold=0.5))
    run(session, 10)
    start = payload(session)
    session.handle_key(key)
    run(session, 80)  # 4 s: the filter (0.4 s) and the delay (0.1 s) have settled
    moved = payload(session) - start
    assert sign * moved[axis] == pytest.approx(0.2 * 0.5, rel=0.1)
    others = np.delete(moved, axis)
    assert np.all(np.abs(others) < 2e-3)


def test_policy_switches_take_effect_live() -> None:
    """Shrink/bloom with α up turns the cables in: the team's radius falls below that of
    fixed-frame (eq. 29) from the same state, and ``-`` brings α back."""
    sessions = [TeleopSession(TeleopSettings()) for _ in range(2)]
    for s in sessions:
        run(s, 10)
    shrinking = sessions[1]
    shrinking.handle_key(ord("3"))
    shrinking.handle_key(KEY_EQUAL)
    shrinking.handle_key(KEY_EQUAL)
    assert shrinking.policy_name == "shrink-bloom" and shrinking.alpha == pytest.approx(0.1)
    for s in sessions:
        run(s, 40)
    radius = [float(s.timeseries()["formation_radius"][-1]) for s in sessions]
    assert radius[1] < radius[0] - 0.05
    assert "alpha +0.10" in shrinking.hud()[1]


def test_learned_policy_runs_on_its_own_action_interface() -> None:
    """A shipped policy trained on the offset interface gets it when selected; the
    baselines get the rate interface back."""
    settings = TeleopSettings(learned=str(REPO / "policies" / "balance_mappo"))
    session = TeleopSession(settings)
    assert session.core.task.action_mode == "rate"
    learned = ord("1") + POLICIES.index("learned")
    session.handle_key(learned)
    assert session.policy_name == "learned" and session.core.task.action_mode == "offset"
    run(session, 20)
    session.handle_key(ord("2"))
    assert session.core.task.action_mode == "rate"
    without = TeleopSession(TeleopSettings())
    without.handle_key(learned)
    assert without.policy_name == "fixed-frame" and "no learned policy" in without.message


def test_a_baseline_the_task_cannot_run_is_refused_by_name() -> None:
    """radius-feedback reads a radius goal, which gap does not have: its key says so and the
    active policy stays; on formation the same key selects it."""
    gap = TeleopSession(TeleopSettings(task="gap"))
    gap.handle_key(ord("6"))
    assert gap.policy_name == "fixed-frame" and "radius-feedback" in gap.message
    with pytest.raises(ValueError, match="radius-feedback"):
        TeleopSettings(task="gap", policy="radius-feedback")
    formation = TeleopSession(TeleopSettings(task="formation"))
    formation.handle_key(ord("6"))
    assert formation.policy_name == "radius-feedback"


def test_an_episode_that_ends_starts_over() -> None:
    """Flown into the floor, the episode ends; the session says why and flies on in a new
    episode, the recorded time running on."""
    session = TeleopSession(TeleopSettings(speed=0.4))
    for _ in range(40):
        session.handle_key(KEY_PAGE_DOWN)
        run(session, 5)
        if session.episode:
            break
    assert session.episode == 1 and "ground_contact" in session.message
    run(session, 5)
    ts = session.timeseries()
    assert np.all(np.diff(ts["t"]) > 0)
    assert ts["episode"][0] == 0 and ts["episode"][-1] == session.episode


def test_recording_replays_bit_for_bit_and_plots(tmp_path: Path) -> None:
    session = TeleopSession(TeleopSettings(seed=3))
    for key, steps in [(KEY_RIGHT, 15), (ord("3"), 5), (KEY_EQUAL, 20), (KEY_DOWN, 10)]:
        session.handle_key(key)
        run(session, steps)
    session.handle_key(KEY_SPACE)
    run(session, 10)
    session.save(tmp_path / "flown")
    again = replay(tmp_path / "flown" / "session.json", tmp_path / "replayed")
    assert again.events == session.events
    flown = dict(np.load(tmp_path / "flown" / "timeseries.npz"))
    replayed = dict(np.load(tmp_path / "replayed" / "timeseries.npz"))
    assert flown.keys() == replayed.keys()
    for key in flown:
        np.testing.assert_array_equal(flown[key], replayed[key], err_msg=key)
    plot_paper_figures(flown, tmp_path / "plots", "teleop")
    assert any((tmp_path / "plots").glob("*.png"))


def test_randomised_physics_episodes_fly_on_the_new_model() -> None:
    """With physics drawn per episode (a new simulator at each reset) the pilot's clock
    follows the new simulator: a press after a new episode still moves the payload."""
    session = TeleopSession(TeleopSettings(env={"randomize": {"payload_mass": 0.1}}))
    run(session, 5)
    session.handle_key(KEY_BACKSPACE)
    run(session, 5)
    start = payload(session)
    session.handle_key(KEY_RIGHT)
    run(session, 60)
    assert payload(session)[0] - start[0] == pytest.approx(0.1, rel=0.15)


def test_a_session_without_recording_keeps_nothing() -> None:
    session = TeleopSession(TeleopSettings(), record=False)
    run(session, 3)
    with pytest.raises(ValueError, match="nothing recorded"):
        session.timeseries()


def test_tension_bar_and_bad_settings() -> None:
    assert tension_bar(0.5, 0.5, 9.5, width=10) == "[..........]  0.50 N"
    assert tension_bar(20.0, 0.5, 9.5, width=10).startswith("[##########]")
    with pytest.raises(ValueError, match="policy must be one of"):
        TeleopSettings(policy="autopilot")
    with pytest.raises(ValueError, match="needs a run folder"):
        TeleopSettings(policy="learned")


def test_without_a_display_the_cli_says_so(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    done = subprocess.run(
        [sys.executable, "-m", "rcdpr_train.apps.teleop", "--duration", "1"],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and "no display" in done.stderr

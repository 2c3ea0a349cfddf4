"""Fly the payload from the keyboard while the team reconfigures: ``rcdpr-teleop``.

The paper's experiment has a person drive the payload with a joypad read at 20 Hz. Here
the keyboard is the joypad: each press of a direction key commands ``speed`` m/s along it
for ``hold`` s of simulated time (a held key's auto-repeat keeps it going), through the
same pipeline as the experiment (:class:`~rcdpr_env.sim.references.JoypadReference` with
the rate, delay, speed and acceleration limits of ``configs/scenarios/paper_experiment``).
Meanwhile an internal-motion policy runs the team through the env's own interface; keys
switch it live. The session is deterministic: the keys are applied at env-step
boundaries and logged with their step, so ``--replay`` runs the same session again
without a screen and writes the same time series bit for bit.

:class:`TeleopSession` is the logic (no window); :func:`fly` puts it in MuJoCo's viewer.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import queue
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rcdpr_agents.base import Policy
from rcdpr_agents.baselines import BASELINES, ShrinkBloom, baselines_for, make_baseline
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import DEFAULT_TASK, formation_radius, task_names
from rcdpr_env.envs.spaces import has_display
from rcdpr_env.envs.tasks import ACTION_INTERFACE_KEYS, make_task_config
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.sim.loop import TickOutput
from rcdpr_env.sim.references import JoypadReference, PayloadReference
from rcdpr_env.sim.scenario import load_scenario, tick_timeseries
from rcdpr_train.checkpoints import atomic_write, atomic_write_text
from rcdpr_train.errors import fail

# GLFW key codes, as MuJoCo's viewer passes them to its key callback.
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP = 262, 263, 264, 265
KEY_PAGE_UP, KEY_PAGE_DOWN = 266, 267
KEY_SPACE, KEY_BACKSPACE, KEY_MINUS, KEY_EQUAL = 32, 259, 45, 61

MOVES: dict[int, tuple[str, tuple[float, float, float]]] = {
    KEY_RIGHT: ("+x", (1.0, 0.0, 0.0)),
    KEY_LEFT: ("-x", (-1.0, 0.0, 0.0)),
    KEY_UP: ("+y", (0.0, 1.0, 0.0)),
    KEY_DOWN: ("-y", (0.0, -1.0, 0.0)),
    KEY_PAGE_UP: ("+z", (0.0, 0.0, 1.0)),
    KEY_PAGE_DOWN: ("-z", (0.0, 0.0, -1.0)),
}
"""Direction keys: the camera looks along +y, so right is +x and up is away (+y)."""

POLICIES = (*(name for name in BASELINES if name != "open-loop"), "learned")
"""Selected by the keys 1, 2, … in this order (``learned`` with ``--policy RUN``). Not
``open-loop``: it plays a schedule against the clock and would not follow the goal the
keys move."""

KEYS_HELP = (
    ("arrows, PgUp/PgDn", "move the payload (x, y, z)"),
    ("space", "stop"),
    (f"1-{len(POLICIES)}", ", ".join(POLICIES)),
    ("- / =", "shrink-bloom alpha down / up"),
    ("backspace", "new episode"),
)

ALPHA_STEP, MAX_ALPHA = 0.05, 0.3  # rad/s: shrink/bloom rate per key press, and its limit
JOYPAD_KEYS = ("rate_hz", "delay", "max_speed", "max_accel", "time_constant")


def key_event(code: int) -> str | None:
    """The session event a key stands for, or None for keys it ignores."""
    if code in MOVES:
        return f"move {MOVES[code][0]}"
    if ord("1") <= code < ord("1") + len(POLICIES):
        return f"policy {POLICIES[code - ord('1')]}"
    return {
        KEY_SPACE: "stop",
        KEY_BACKSPACE: "reset",
        KEY_MINUS: "alpha -",
        KEY_EQUAL: "alpha +",
    }.get(code)


class KeyboardPilot:
    """Velocity commands from key presses, in simulated time.

    A press of direction d at time t commands ``speed · d`` over ``[t, t + hold)``;
    another press of d extends it, and the directions add. ``command(t)`` counts only
    presses made at or before t, so the joypad pipeline, which may read a command after
    the fact, stays causal.
    """

    def __init__(self, speed: float, hold: float) -> None:
        if not speed > 0 or not hold > 0:
            raise ValueError(f"speed and hold must be > 0, got {speed}, {hold}")
        self.speed, self.hold = float(speed), float(hold)
        self._presses: dict[tuple[float, float, float], tuple[float, float]] = {}

    def press(self, direction: tuple[float, float, float], t: float) -> None:
        start, until = self._presses.get(direction, (t, t))
        self._presses[direction] = (start if until > t else t, t + self.hold)

    def stop(self, t: float) -> None:
        """End every command from t on."""
        self._presses = {d: (s, min(u, t)) for d, (s, u) in self._presses.items() if s < t}

    def command(self, t: float) -> Array:
        v = np.zeros(3)
        for direction, (start, until) in self._presses.items():
            if start <= t < until:
                v += self.speed * np.asarray(direction)
        return v


class PilotReference:
    """The pilot's joypad reference as the env and the policies read it.

    A :class:`JoypadReference` only goes forward in time, and the pilot's future input
    is unknown. Samples up to the end of the env step in progress (``clock() + horizon``)
    advance it; a policy's look-ahead beyond that (the baselines read the reference a
    filter lag ahead) is answered by a throw-away copy, which holds the pilot's input as
    it is now.
    """

    def __init__(self, joypad: JoypadReference, clock: Callable[[], float], horizon: float):
        self.joypad, self.clock, self.horizon = joypad, clock, horizon

    def reset(self) -> None:
        self.joypad.reset()

    def sample(self, t: float) -> PayloadReference:
        if t > self.clock() + self.horizon:
            return copy.deepcopy(self.joypad).sample(t)
        return self.joypad.sample(t)


@dataclass(frozen=True)
class TeleopSettings:
    """What a session is made of (saved with it, so that it can be replayed)."""

    task: str = DEFAULT_TASK
    seed: int = 0
    speed: float = 0.2  # m/s per direction key
    hold: float = 0.5  # s of simulated time a press commands
    policy: str = "fixed-frame"  # the one active at the start
    learned: str | None = None  # run folder or .zip for the ``learned`` key
    env: Mapping[str, Any] = field(default_factory=dict)  # env overrides

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        if self.policy in BASELINES and self.policy not in baselines_for(self.task):
            raise ValueError(f"policy {self.policy!r} does not run on {self.task!r}")
        if self.policy == "learned" and self.learned is None:
            raise ValueError("policy 'learned' needs a run folder (--policy RUN)")
        make_task_config(self.task, dict(self.env))  # bad task keys fail here, by name


class TeleopSession:
    """A pilot, the team and its switchable policy: one env step per :meth:`step`."""

    def __init__(self, settings: TeleopSettings, record: bool = True) -> None:
        self.settings = settings
        self.record = record  # keep every step's tick (for timeseries / save)
        learned = LearnedPolicy.load(settings.learned) if settings.learned else None
        own = dict(learned.env_overrides) if learned is not None else {}
        task_env = {k: v for k, v in own.items() if k not in ACTION_INTERFACE_KEYS}
        self.core = TransportCore(settings.task, **{**task_env, **settings.env})
        default_interface = {k: getattr(self.core.task, k) for k in ACTION_INTERFACE_KEYS}
        self._interfaces = {name: default_interface for name in BASELINES}
        self._policies: dict[str, Policy] = {
            name: make_baseline(name, settings.task)
            for name in baselines_for(settings.task)
            if name != "shrink-bloom" and name in POLICIES
        }
        self.alpha = 0.0
        self._policies["shrink-bloom"] = ShrinkBloom(schedule=[(0.0, math.inf, 0.0)])
        if learned is not None:
            self._policies["learned"] = learned
            self._interfaces["learned"] = {
                **default_interface,
                **{k: own[k] for k in ACTION_INTERFACE_KEYS if k in own},
            }
        joypad = load_scenario("paper_experiment").reference
        self._joypad = {key: float(joypad[key]) for key in JOYPAD_KEYS}
        self.events: list[tuple[int, str]] = []  # (step, event) as applied
        self.steps = 0
        self.episode = 0
        self.message = ""
        self.session_time = 0.0  # simulated time over all episodes
        self._recorded: list[tuple[float, int, TickOutput]] = []
        self.policy_name = settings.policy
        self._new_episode()

    # ------------------------------------------------------------------ events
    @property
    def policy(self) -> Policy:
        return self._policies[self.policy_name]

    def handle_key(self, code: int) -> str | None:
        """Apply what key ``code`` stands for (logged for replay); the event, or None."""
        event = key_event(code)
        if event is not None:
            self.apply(event)
        return event

    def apply(self, event: str) -> None:
        """Apply one event (see :func:`key_event`) now, between two env steps."""
        kind, _, arg = event.partition(" ")
        t = self.core.loop.sim.time
        if kind == "move":
            direction = next(d for name, d in MOVES.values() if name == arg)
            self.pilot.press(direction, t)
        elif kind == "stop":
            self.pilot.stop(t)
        elif kind == "reset":
            self.episode += 1
            self._new_episode()
        elif kind == "policy":
            if arg not in self._policies:
                self.message = (
                    "no learned policy (start with --policy RUN)"
                    if arg == "learned"
                    else f"{arg} does not run on {self.settings.task}"
                )
                return
            self._select(arg)
        elif kind == "alpha":
            step = ALPHA_STEP if arg == "+" else -ALPHA_STEP
            self.alpha = float(np.clip(round(self.alpha + step, 6), -MAX_ALPHA, MAX_ALPHA))
            shrink_bloom = self._policies["shrink-bloom"]
            assert isinstance(shrink_bloom, ShrinkBloom)
            shrink_bloom.schedule = [(0.0, math.inf, self.alpha)]
        else:
            raise ValueError(f"unknown teleoperation event {event!r}")
        self.events.append((self.steps, event))

    def _select(self, name: str, announce: bool = True) -> None:
        self.policy_name = name
        self.core.task = dataclasses.replace(self.core.task, **self._interfaces[name])
        self.policy.reset(self.core, self.settings.seed + self.episode)
        if announce:
            self.message = f"policy: {name}"

    def _new_episode(self) -> None:
        self.pilot = KeyboardPilot(self.settings.speed, self.settings.hold)
        rng = np.random.default_rng(self.settings.seed + self.episode)
        self._episode_start = self.session_time
        start = np.asarray(self.core.system.initial_position, dtype=float)
        joypad = JoypadReference(start, self.pilot.command, **self._joypad)
        loop = self.core.loop  # its simulator is replaced by a randomised reset: read it late
        reference = PilotReference(joypad, lambda: loop.sim.time, self.core.step_dt)
        self.obs, _ = self.core.reset(rng, reference=reference)
        self._select(self.policy_name, announce=False)

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """One env step of the active policy; an episode that ends starts over."""
        outcome = self.core.step(self.policy.act(self.obs, self.core))
        self.obs = outcome.observations
        self.steps += 1
        self.session_time = self._episode_start + self.core.loop.sim.time
        assert self.core.last is not None
        if self.record:
            self._recorded.append((self._episode_start, self.episode, self.core.last))
        if outcome.terminated:
            self.message = f"episode ended: {termination_reason(outcome.info)}"
            self.episode += 1
            self._new_episode()

    def hud(self) -> tuple[str, str]:
        """The heads-up display: a label column and a value column (the keys are
        :data:`KEYS_HELP`)."""
        out, core = self.core.last, self.core
        assert out is not None
        tension = core.system.tension
        labels = ["policy", "payload error", "tension distribution", "formation radius"]
        name = self.policy_name
        if name == "shrink-bloom":
            name += f" (alpha {self.alpha:+.2f} rad/s)"
        error = np.linalg.norm(out.reference.position - out.payload.position)
        values = [
            name,
            f"{1e3 * error:.2f} mm",
            "feasible" if out.tension.feasible else "INFEASIBLE",
            f"{formation_radius(out.payload.position, out.drones.position):.3f} m",
        ]
        for i, t in enumerate(out.tension_meas):
            labels.append(f"cable {i}")
            values.append(tension_bar(float(t), tension.t_min, tension.t_max))
        if self.message:
            labels.append("")
            values.append(self.message)
        return "\n".join(labels), "\n".join(values)

    # ------------------------------------------------------------------ records
    def timeseries(self) -> dict[str, Array]:
        """The session's env steps in ``rcdpr-reproduce``'s ``timeseries.npz`` layout, the
        time running on over episodes (``episode`` says which each sample is from)."""
        if not self._recorded:
            raise ValueError("nothing recorded: the session runs with record=False or ran no step")
        ticks = [out for _, _, out in self._recorded]
        ts = tick_timeseries(ticks, self.core.system)
        ts["t"] = ts["t"] + np.array([start for start, _, _ in self._recorded])
        ts["episode"] = np.array([episode for _, episode, _ in self._recorded], dtype=np.int64)
        return ts

    def save(self, out_dir: Path) -> None:
        """``timeseries.npz`` and ``session.json`` (settings and events, for ``--replay``)."""
        out_dir.mkdir(parents=True, exist_ok=True)
        arrays = self.timeseries()

        def write_npz(path: Path) -> None:
            with open(path, "wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]

        atomic_write(out_dir / "timeseries.npz", write_npz)
        record = {
            "settings": {**dataclasses.asdict(self.settings), "env": dict(self.settings.env)},
            "steps": self.steps,
            "events": [[step, event] for step, event in self.events],
        }
        atomic_write_text(out_dir / "session.json", json.dumps(record, indent=2) + "\n")


def tension_bar(t: float, t_min: float, t_max: float, width: int = 12) -> str:
    """``[#####.......] 3.20 N``: the tension's place in ``[t_min, t_max]``."""
    u = min(max((t - t_min) / (t_max - t_min), 0.0), 1.0)
    filled = round(u * width)
    return f"[{'#' * filled}{'.' * (width - filled)}] {t:5.2f} N"


def replay(session_file: Path, out_dir: Path) -> TeleopSession:
    """Run a saved session again without a screen (its events at their steps); save it."""
    record = json.loads(Path(session_file).read_text())
    session = TeleopSession(TeleopSettings(**record["settings"]))
    events: dict[int, list[str]] = {}
    for step, event in record["events"]:
        events.setdefault(int(step), []).append(str(event))
    for step in range(int(record["steps"])):
        for event in events.get(step, []):
            session.apply(event)
        session.step()
    session.save(out_dir)
    return session


class _Overlay:
    """The HUD text, handed to the viewer from a thread of its own: ``set_texts`` waits for
    the viewer's next frame (a quarter second with software rendering), and the session
    must not."""

    def __init__(self, viewer: Any) -> None:
        self._viewer = viewer
        self._latest: tuple[str, str] | None = None
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def show(self, texts: tuple[str, str]) -> None:
        self._latest = texts

    def _run(self) -> None:
        import mujoco

        small = mujoco.mjtFontScale.mjFONTSCALE_100
        keys = (
            small,
            mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
            "\n".join(k for k, _ in KEYS_HELP),
            "\n".join(v for _, v in KEYS_HELP),
        )
        shown = None
        while self._running and self._viewer.is_running():
            latest = self._latest
            if latest is not None and latest != shown:
                status = (small, mujoco.mjtGridPos.mjGRID_TOPLEFT, *latest)
                self._viewer.set_texts([status, keys])
                shown = latest
            time.sleep(0.02)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5.0)


def _step_with_keys(session: TeleopSession, keys: queue.SimpleQueue[int]) -> None:
    """Apply the keys that came in, take one env step and colour the cables by tension."""
    from rcdpr_env.sim.render import tension_colours

    while not keys.empty():
        session.handle_key(keys.get())
    session.step()
    out, tension = session.core.last, session.core.system.tension
    assert out is not None
    session.core.model.tendon_rgba[:] = tension_colours(
        out.tension_meas, tension.t_min, tension.t_max
    )


def fly(
    session: TeleopSession,
    duration: float | None = None,
    realtime: bool = True,
    out_dir: Path | None = None,
    video: bool = False,
    wait_for_key: bool = False,
) -> None:
    """Open MuJoCo's viewer on the session and run it until the window closes (or for
    ``duration`` s of simulated time); keys act between env steps. Saves the session
    (and an MP4 of the track camera with ``video``) into ``out_dir``.

    With ``wait_for_key`` the simulation holds at its first step until a key reaches the
    window (the key then acts at step 0): the pilot, or a script, that gets the focus
    late loses no flight time."""
    import mujoco
    import mujoco.viewer

    from rcdpr_env.sim.render import FrameRenderer, write_video

    keys: queue.SimpleQueue[int] = queue.SimpleQueue()
    frames: list[Array] = []
    renderer: FrameRenderer | None = None
    step_dt = session.core.step_dt
    max_steps = None if duration is None else round(duration / step_dt)
    while True:
        core = session.core
        model = core.model
        before = set(threading.enumerate())
        with mujoco.viewer.launch_passive(
            model, core.data, key_callback=keys.put, show_left_ui=False, show_right_ui=False
        ) as viewer:
            viewer_threads = set(threading.enumerate()) - before
            viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            viewer.cam.trackbodyid = core.loop.sim.index.payload_body
            viewer.cam.distance, viewer.cam.elevation, viewer.cam.azimuth = 4.0, -15.0, 90.0
            groups = np.array(viewer.opt.geomgroup)
            hud = _Overlay(viewer)
            clock = time.perf_counter()
            while viewer.is_running() and core.model is model:
                if max_steps is not None and session.steps >= max_steps:
                    break
                if wait_for_key and keys.empty():
                    hud.show(("", "press a key to start"))
                    viewer.sync()
                    time.sleep(step_dt)
                    clock = time.perf_counter()
                    continue
                wait_for_key = False
                with viewer.lock():  # the viewer's own keys (e.g. its reset) wait
                    _step_with_keys(session, keys)
                    viewer.opt.geomgroup[:] = groups  # undo the viewer's own use of 1-6
                hud.show(session.hud())
                viewer.sync()
                if video:
                    renderer = renderer or FrameRenderer(model)
                    frames.append(renderer.render(core.data))
                if realtime:
                    clock += step_dt
                    time.sleep(max(0.0, clock - time.perf_counter()))
            hud.close()
            finished = not viewer.is_running() or core.model is model
        for thread in viewer_threads:  # let its render loop end before anything is freed
            thread.join(timeout=10.0)
        if finished:  # else the episode's physics was redrawn: reopen on the new model
            break
    if out_dir is not None:
        session.save(out_dir)
        if video and frames:
            write_video(frames, out_dir / "teleop.mp4", 1.0 / step_dt)
    if renderer is not None:
        renderer.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``rcdpr-teleop``: fly a task's payload from the keyboard, or replay a session."""
    import argparse
    import os

    parser = argparse.ArgumentParser(
        prog="rcdpr-teleop",
        description="Fly the payload with the keyboard while the team reconfigures "
        "(MuJoCo's viewer; keys in the window's top-left corner).",
    )
    parser.add_argument("--task", default=DEFAULT_TASK, help=f"one of {', '.join(task_names())}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--policy", dest="learned", default=None, help=f"run folder for key {len(POLICIES)}"
    )
    parser.add_argument("--start", default="fixed-frame", choices=POLICIES, help="first policy")
    parser.add_argument("--speed", type=float, default=0.2, help="m/s per direction key")
    parser.add_argument("--hold", type=float, default=0.5, help="s a key press commands")
    parser.add_argument("--record", type=Path, default=None, help="folder for the session")
    parser.add_argument("--video", action="store_true", help="also record an MP4")
    parser.add_argument("--duration", type=float, default=None, help="stop after this (sim s)")
    parser.add_argument("--replay", type=Path, default=None, help="session.json to run again")
    parser.add_argument(
        "--wait-for-key", action="store_true", help="hold the simulation until the first key"
    )
    args = parser.parse_args(argv)
    try:
        if args.replay is not None:
            out = args.record or args.replay.parent / "replay"
            if out.resolve() == args.replay.parent.resolve():
                raise ValueError(
                    f"--record {out} is the folder of the session it replays: the replay "
                    "would write over that recording; record it into another folder"
                )
            replay(args.replay, out)
            print(f"rcdpr-teleop: replayed {args.replay} into {out}")
            return 0
        if not has_display():
            raise RuntimeError("no display: set DISPLAY (e.g. run under Xvfb) to open the viewer")
        os.environ.setdefault("MUJOCO_GL", "glfw")
        settings = TeleopSettings(
            task=args.task,
            seed=args.seed,
            speed=args.speed,
            hold=args.hold,
            policy=args.start,
            learned=args.learned,
        )
        session = TeleopSession(settings, record=args.record is not None)
        fly(session, args.duration, True, args.record, args.video, args.wait_for_key)
    except (ValueError, RuntimeError, OSError) as err:
        return fail("rcdpr-teleop", err)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

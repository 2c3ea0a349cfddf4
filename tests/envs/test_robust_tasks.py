"""The robust-transport tasks: unknown_load, drone_fault, gusts.

Each draws what goes wrong per episode from its YAML's ranges (checked at construction,
naming the field), applies it the way its module says (checked here against the stated
rule, not the module's own arithmetic), and is deterministic per seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import observation_slices
from rcdpr_env.validation import ConfigError

ROBUST = ("unknown_load", "drone_fault", "gusts")


@pytest.mark.parametrize("task", ROBUST)
def test_the_same_seed_gives_the_same_episode(task: str) -> None:
    runs = []
    for _ in range(2):
        core = TransportCore(task)
        obs, _ = core.reset(np.random.default_rng(5))
        rows = [obs]
        for k in range(60):
            rows.append(core.step(np.full((8, 2), 0.1 * math.sin(k))).observations)
        runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])


def test_unknown_load_draws_a_payload_the_controller_does_not_know() -> None:
    core = TransportCore("unknown_load")
    nominal = core.system.payload
    drawn = []
    for seed in range(6):
        core.reset(np.random.default_rng(seed))
        true = core.loop.sim.cfg.payload
        drawn.append((true.mass, *true.com))
        assert core.loop.body.mass == nominal.mass  # the controller plans with the nominal
        np.testing.assert_array_equal(core.loop.body.com_local, nominal.com)
        assert abs(true.mass - nominal.mass) <= 0.2 * nominal.mass + 1e-12
        assert np.all(np.abs(np.asarray(true.com) - nominal.com) <= 0.065 + 1e-12)
    assert len({row[0] for row in drawn}) == 6 and np.ptp(np.array(drawn)[:, 1:]) > 0.02


def test_unknown_load_stiffens_only_its_own_payload_attitude_gains() -> None:
    """The task's controller setting: rotation gains 256 and 32, the position gains and
    every other task's gains the paper's 64 and 16."""
    gains = TransportCore("unknown_load").system.gains
    np.testing.assert_array_equal(gains.payload_kp, [64, 64, 64, 256, 256, 256])
    np.testing.assert_array_equal(gains.payload_kd, [16, 16, 16, 32, 32, 32])
    for task in ("balance", "drone_fault", "gusts"):
        gains = TransportCore(task).system.gains
        np.testing.assert_array_equal(gains.payload_kp, np.full(6, 64.0))
        np.testing.assert_array_equal(gains.payload_kd, np.full(6, 16.0))


def test_unknown_load_refuses_ranges_beyond_what_it_was_measured_on() -> None:
    with pytest.raises(ConfigError, match="measured up to there") as err:
        TransportCore("unknown_load", randomize={"payload_com": 0.07})
    assert err.value.path == "task.randomize.payload_com"
    TransportCore("balance", randomize={"payload_com": 0.07})  # balance has no such limit


@pytest.mark.parametrize(
    ("task", "disturbance", "path"),
    [
        ("drone_fault", {"fault_time": [1.0, 8.0]}, "task.disturbance.fault_time"),
        ("drone_fault", {"share": [0.02, 0.5]}, "task.disturbance.share"),
        ("gusts", {"peak_force": [2.0, 6.0]}, "task.disturbance.peak_force"),
        ("gusts", {"count": 5}, "task.disturbance.count"),
    ],
)
def test_disturbances_beyond_what_a_task_was_measured_on_are_refused(
    task: str, disturbance: dict, path: str
) -> None:
    with pytest.raises(ConfigError, match="oracle were measured there") as err:
        TransportCore(task, disturbance=disturbance)
    assert err.value.path == path


def test_disturbances_within_what_a_task_was_measured_on_are_taken() -> None:
    core = TransportCore("drone_fault", disturbance={"fault_time": 3.0, "share": [0.05, 0.1]})
    assert core.scene.fault.fault_time == (3.0, 3.0)


def test_drone_fault_lowers_one_bound_and_thrust_at_the_fault_time() -> None:
    core = TransportCore("drone_fault")
    core.reset(np.random.default_rng(3))
    scene, t_max, max_thrust = core.scene, core.system.tension.t_max, core.system.drone.max_thrust
    drone, share, when = scene.faulty % 8, scene.share, scene.fault_time
    assert 2.0 <= when <= 8.0 and 0.02 <= share <= 0.1
    thrust = core.model.actuator_ctrlrange[core.loop.sim.index.thrust_actuators, 1]
    before, after = None, None
    while core.loop.sim.time < when + 0.2:
        info = core.step(np.zeros((8, 2))).info
        if core.loop.sim.time < when:
            before = info["tension_max"]
        else:
            after = info["tension_max"]
    assert before is not None and after is not None
    np.testing.assert_array_equal(before, np.full(8, t_max))
    expected = np.full(8, t_max)
    expected[drone] = max(share * t_max, 2 * core.system.tension.t_min)  # kept above t_min
    np.testing.assert_allclose(after, expected)
    hover = core.system.drone.mass * core.system.gravity
    thrust = core.model.actuator_ctrlrange[core.loop.sim.index.thrust_actuators, 1]
    assert thrust[drone] == pytest.approx(hover + share * (max_thrust - hover))
    assert np.all(np.delete(thrust, drone) == max_thrust)
    assert np.all(info["tension_cmd"] <= expected + 1e-9)  # the distribution keeps to it
    core.reset(np.random.default_rng(4))  # a new episode: whole again
    np.testing.assert_array_equal(core.loop.tension_bounds[1], np.full(8, t_max))
    thrust = core.model.actuator_ctrlrange[core.loop.sim.index.thrust_actuators, 1]
    assert np.all(thrust == max_thrust)


def test_drone_fault_broadcasts_its_severity_to_every_drone_from_the_fault_on() -> None:
    core = TransportCore("drone_fault")
    core.reset(np.random.default_rng(5))
    scene = core.scene
    goal = observation_slices()["goal"]
    seen_before = seen_after = False
    while core.loop.sim.time < scene.fault_time + 0.2:
        obs = core.step(np.zeros((8, 2))).observations
        severity = obs[:, goal][:, 2]
        if core.loop.sim.time < scene.fault_time:
            np.testing.assert_array_equal(severity, 0.0)
            seen_before = True
        elif core.loop.sim.time > scene.fault_time + 0.1:
            np.testing.assert_array_equal(severity, np.float32(1.0 - scene.share))
            seen_after = True
    assert seen_before and seen_after


def test_gusts_are_a_steady_wind_and_one_minus_cosine_pulses() -> None:
    core = TransportCore("gusts", wind_force_std=0.0)
    core.reset(np.random.default_rng(2))
    scene = core.scene
    assert 2 <= len(scene.onsets) <= 4
    steady = scene.steady
    assert 2.0 <= np.linalg.norm(steady) <= 4.0 and steady[2] == 0.0
    ramp = core.task.reference["ramp_time"]
    forces = scene.external_forces(0.0, 8)
    assert forces is not None and np.all(forces[0] == 0.0)  # faded in from rest
    k = 0
    t0, duration, peak = scene.onsets[k], scene.durations[k], scene.forces[k]
    others = [j for j in range(len(scene.onsets)) if j != k]
    alone = [
        t
        for t in np.linspace(t0, t0 + duration, 9)
        if t > ramp
        and all(not (scene.onsets[j] <= t <= scene.onsets[j] + scene.durations[j]) for j in others)
    ]
    assert alone
    for t in alone:
        forces = scene.external_forces(t, 8)
        assert forces is not None
        shape = 0.5 * (1.0 - math.cos(2 * math.pi * (t - t0) / duration))
        np.testing.assert_allclose(forces[0], steady + shape * peak, atol=1e-12)
        drone = scene.steady_drone + shape * scene.drone_shares[k]
        np.testing.assert_allclose(forces[1], np.tile(drone, (8, 1)), atol=1e-12)
    assert 2.0 <= np.linalg.norm(peak) <= 4.0 and abs(peak[2]) <= 0.3 * np.linalg.norm(peak)
    share = np.linalg.norm(scene.steady_drone) / np.linalg.norm(steady)
    assert 0.3 <= share <= 0.5


@pytest.mark.parametrize(
    ("task", "disturbance", "path"),
    [
        ("gusts", {"count": [-1, 2]}, "task.disturbance.count"),
        ("gusts", {"duration": 0}, "task.disturbance.duration"),
        ("gusts", {"vertical": [0.0, 2.0]}, "task.disturbance.vertical"),
        ("gusts", {"blast": 1.0}, "task.disturbance.blast"),
        ("drone_fault", {"share": [0.0, 0.5]}, "task.disturbance.share"),
        ("drone_fault", {"fault_time": [-1.0, 2.0]}, "task.disturbance.fault_time"),
        ("unknown_load", {"anything": 1}, "task.disturbance.anything"),
    ],
)
def test_a_bad_disturbance_setting_names_its_field(task: str, disturbance: dict, path: str) -> None:
    with pytest.raises(ConfigError) as err:
        TransportCore(task, disturbance=disturbance)
    assert err.value.path == path, str(err.value)

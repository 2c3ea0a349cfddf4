"""The open-loop baseline: a schedule of actions read against the clock, and nothing else."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import baselines_for, make_baseline
from rcdpr_agents.open_loop import OpenLoop, Schedule, schedule_path
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import task_names


def _schedule(m: int = 2) -> Schedule:
    actions = np.zeros((3, m, 2))
    actions[1] = 0.5
    actions[2, :, 1] = -1.0
    return Schedule(np.array([0.0, 1.0, 3.0]), actions, {"method": "by hand"})


def test_interpolates_between_knots_and_holds_outside() -> None:
    s = _schedule()
    np.testing.assert_allclose(s.at(-1.0), 0.0)
    np.testing.assert_allclose(s.at(0.5), 0.25)
    np.testing.assert_allclose(s.at(2.0), [[0.25, -0.25]] * 2)
    np.testing.assert_allclose(s.at(9.0), [[0.0, -1.0]] * 2)


def test_yaml_round_trip_keeps_the_schedule_and_its_record() -> None:
    s = _schedule()
    back = Schedule.from_yaml(s.to_yaml(), "here")
    np.testing.assert_array_equal(back.times, s.times)
    np.testing.assert_array_equal(back.actions, s.actions)
    assert back.search == {"method": "by hand"}


@pytest.mark.parametrize(
    ("times", "shape", "value", "needle"),
    [
        ([0.0, 0.0], (2, 2, 2), 0.0, "increasing"),
        ([0.0, 1.0], (3, 2, 2), 0.0, "shape"),
        ([0.0, 1.0], (2, 2, 3), 0.0, "shape"),
        ([0.0, 1.0], (2, 2, 2), 1.5, r"\[-1, 1\]"),
        ([0.0, 1.0], (2, 2, 2), np.nan, "finite"),
    ],
)
def test_bad_schedules_are_refused(times: list, shape: tuple, value: float, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        Schedule(np.array(times), np.full(shape, value))


def test_not_a_schedule_file_names_the_file() -> None:
    with pytest.raises(ValueError, match=r"somewhere\.yaml: not an open-loop schedule"):
        Schedule.from_yaml("open_loop: {times: [0]}\n", "somewhere.yaml")


def test_actions_depend_on_time_only() -> None:
    """The same action at the same time whatever the observations or the state; a team
    of another size is refused at reset."""
    core = TransportCore("balance")
    policy = make_baseline("open-loop", "balance")
    assert isinstance(policy, OpenLoop)
    obs, _ = core.reset(np.random.default_rng(0))
    policy.reset(core, 0)
    first = policy.act(obs, core)
    np.testing.assert_array_equal(
        policy.act(np.random.default_rng(1).normal(size=obs.shape), core), first
    )
    for _ in range(30):
        core.step(np.ones((core.num_agents, 2)))
    expected = policy.schedule.at(core.loop.sim.time)
    np.testing.assert_array_equal(policy.act(obs, core), expected)
    small = TransportCore("balance", num_drones=4)
    small.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="for 8 drones, the env has 4"):
        policy.reset(small, 0)


@pytest.mark.parametrize("task", task_names())
def test_every_task_has_a_searched_schedule(task: str) -> None:
    """A committed file per task, for its team, found on tuning seeds (its record says so)."""
    assert "open-loop" in baselines_for(task)
    schedule = Schedule.load(task)
    assert schedule.num_drones == TransportCore(task).num_agents
    assert "tuning" in schedule.search["seeds"] and schedule.search["method"]
    first = int(str(schedule.search["seeds"]).split("-")[0])
    assert 10_000 <= first < 20_000


def test_a_task_without_a_schedule_does_not_run_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    import rcdpr_agents.baselines as baselines

    monkeypatch.setattr(baselines, "schedule_path", lambda task: tmp_path / f"{task}.yaml")
    assert "open-loop" not in baselines.baselines_for("balance")
    with pytest.raises(ValueError, match="no schedule for task 'balance'"):
        baselines.make_baseline("open-loop", "balance")
    assert schedule_path("balance").is_file()  # the real one is untouched


def test_the_committed_schedule_plays_an_episode() -> None:
    stats = run_episode(TransportCore("gap"), make_baseline("open-loop", "gap"), 1000, max_steps=40)
    assert stats.steps == 40 or stats.termination_reason is not None

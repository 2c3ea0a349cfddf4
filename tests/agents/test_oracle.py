"""The privileged shape oracle (rcdpr_agents.oracle): its candidate holds the stated
shape, playing ahead leaves the env alone and foretells exactly what the env does, it
picks the better of its candidate motions and then flies exactly that motion, and it
keeps an episode whole that eq. (29) loses."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents.base import run_episode
from rcdpr_agents.baselines import baselines_for, make_baseline
from rcdpr_agents.oracle import Shape, ShapeOracle, _HoldShape, oracle_for, play_ahead
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import task_names, task_spec


def _polar(core: TransportCore) -> np.ndarray:
    """Each reference cable's polar angle from the action frame's z axis (rad)."""
    n = core.frame_directions()
    return np.arccos(np.clip(n[:, 2], -1.0, 1.0))


@pytest.mark.parametrize("mode", ["rate", "offset"])
def test_a_candidate_steers_every_cable_to_its_shape(mode: str) -> None:
    core = TransportCore("balance", action_mode=mode, num_drones=6)
    core.reset(np.random.default_rng(0))
    rest = _polar(core)
    shape = Shape(shrink=-0.1, lean=0.08, heading=1.0)
    policy = _HoldShape(shape)
    obs = core.last_obs
    for _ in range(100):  # 5 s: the offset law (2 1/s) has long converged
        obs = core.step(policy.act(obs, core)).observations
    expected = rest + shape.offsets(core.actions.rest_azimuth)
    np.testing.assert_allclose(_polar(core), expected, atol=0.01)


def test_playing_ahead_foretells_the_env_and_leaves_it_alone() -> None:
    core = TransportCore("drone_fault")
    core.reset(np.random.default_rng(7))
    before = core.data.qpos.copy(), core.data.qvel.copy(), core.loop.sim.time
    policy = _HoldShape(Shape(lean=0.1), start=core.scene.onset())
    whole, steps, reward = play_ahead(core, policy, max_steps=300)
    assert np.array_equal(core.data.qpos, before[0]) and np.array_equal(core.data.qvel, before[1])
    assert core.loop.sim.time == before[2]
    total, obs = 0.0, core.last_obs
    for k in range(steps):
        out = core.step(policy.act(obs, core))
        total, obs = total + out.reward, out.observations
        if out.terminated:
            assert k + 1 == steps and not whole
            break
    if core.system.backend == "numba":
        assert total == reward  # bit for bit: the copy is the env
    else:  # a copy rebuilds OSQP's workspaces (OsqpTensionSolver.__setstate__): 1e-12 N
        assert total == pytest.approx(reward, rel=1e-9, abs=0.0)


def test_the_oracle_flies_the_best_of_its_motions_exactly() -> None:
    core = TransportCore("balance", num_drones=4)
    seed = 3
    own = {
        name: run_episode(core, make_baseline(name, "balance"), seed)
        for name in ("zero", "fixed-frame")
    }
    scores = {
        name: (s.termination_reason is None, s.steps, s.total_reward) for name, s in own.items()
    }
    assert len(set(scores.values())) == 2  # the two motions differ on this seed
    oracle = ShapeOracle(
        shapes=(), motions=[(n, lambda n=n: make_baseline(n, "balance")) for n in scores]
    )
    stats = run_episode(core, oracle, seed)
    best = max(scores, key=lambda name: scores[name])
    assert oracle.choice == best and oracle.shape is None
    if core.system.backend == "numba":
        assert stats.total_reward == own[best].total_reward  # bit for bit: that motion's episode
    else:
        assert stats.total_reward == pytest.approx(own[best].total_reward, rel=1e-9, abs=0.0)


def test_each_task_names_the_motions_its_oracle_adds() -> None:
    for task in task_names():  # each a baseline the task runs
        assert set(task_spec(task).scene.oracle_motions) <= set(baselines_for(task)), task
    assert [name for name, _ in oracle_for("gusts").motions] == ["greedy"]
    assert oracle_for("balance").motions == () and oracle_for("unknown_load").motions == ()
    with pytest.raises(ValueError, match="at least one shape or motion"):
        ShapeOracle(shapes=())


@pytest.mark.slow
def test_the_oracle_keeps_an_unknown_load_that_eq29_loses() -> None:
    core = TransportCore("unknown_load")
    seed = 30004  # a study seed (docs/learning.md): eq. (29) loses it within a second
    assert run_episode(core, make_baseline("fixed-frame", "unknown_load"), seed).steps < 400
    oracle = ShapeOracle()
    stats = run_episode(core, oracle, seed)
    assert stats.termination_reason is None and stats.steps == 400
    assert oracle.shape != Shape()  # it did not keep the rest shape

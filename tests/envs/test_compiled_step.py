"""The compiled run of a step's ticks (controller, ``mj_step`` and tick checks in one call,
``rcdpr_env.sim.compiled_run``) against the Python ticks of the same engine
(``ClosedLoop.run_ticks`` with ``compiled_ticks`` off): the same trajectory bit for bit,
the same reasons. Both sides run the same compiled controller, so the IEEE operations and
their order are the same on any CPU."""

from __future__ import annotations

import copy
import os
import pickle

import mujoco
import numpy as np
import pytest

from rcdpr_env.envs.core import StepOutcome, TransportCore
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_env.sim.native import mj_step_function
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.ticks import MAX_SPEED

from .env_testlib import TASKS

pytestmark = [
    pytest.mark.skipif(
        mj_step_function() is None, reason="this MuJoCo build ships no loadable C library"
    ),
    pytest.mark.skipif(
        os.environ.get("RCDPR_BACKEND") == "numpy",
        reason="the compiled step against the Python one: the compiled pass runs it",
    ),
]

NUMBA = {"system_overrides": ["backend=numba"]}  # also under RCDPR_BACKEND=numpy

NOISY = {
    "randomize": {"payload_mass": 0.2, "payload_com": 0.002, "cable_length": 0.01},
    "wind_force_std": 0.3,
    "action_delay_steps": 1,
}


def pair(task: str, **overrides: object) -> tuple[TransportCore, TransportCore]:
    """A compiled-step core and a Python-tick core of the same env."""
    compiled = TransportCore(task, **NUMBA, **overrides)
    reference = TransportCore(task, **NUMBA, **overrides)
    assert compiled.loop.compiled_ticks
    reference.loop.compiled_ticks = False
    return compiled, reference


def assert_same_step(a: StepOutcome, b: StepOutcome) -> None:
    assert np.array_equal(a.observations, b.observations)
    assert a.reward == b.reward and a.terminated == b.terminated
    assert a.info.keys() == b.info.keys()
    for key in a.info:
        assert np.array_equal(a.info[key], b.info[key]), key


def run_both(task: str, scale: float, steps: int, seed: int, **overrides: object) -> list[str]:
    """Step both cores with the same random actions through episodes; the reasons seen."""
    compiled, reference = pair(task, **overrides)
    rng = np.random.default_rng(seed)
    reasons = []
    compiled.reset(np.random.default_rng(seed))
    reference.reset(np.random.default_rng(seed))
    for _ in range(steps):
        actions = rng.uniform(-scale, scale, (compiled.num_agents, 2))
        a, b = compiled.step(actions), reference.step(actions)
        assert_same_step(a, b)
        assert np.array_equal(compiled.data.qpos, reference.data.qpos)
        assert np.array_equal(compiled.data.qvel, reference.data.qvel)
        if a.terminated:
            reasons.append(termination_reason(a.info))
            compiled.reset(np.random.default_rng(seed + len(reasons)))
            reference.reset(np.random.default_rng(seed + len(reasons)))
    return reasons


@pytest.mark.parametrize("task", TASKS)
def test_compiled_step_is_the_python_ticks_bit_for_bit(task: str) -> None:
    """Random actions, small and large: whole episodes and early ends, tick reasons
    (slack, infeasible) among them, identical in every observation, reward, info entry
    and MuJoCo state."""
    reasons = run_both(task, 0.3, 120, seed=1) + run_both(task, 1.0, 150, seed=2)
    assert reasons  # the large actions end episodes


def test_tick_reasons_agree() -> None:
    """The slack and infeasibility timers run in compiled code: both reasons occur and
    agree (balance with large rate commands ends in either)."""
    seen: set[str] = set()
    for seed in range(3):
        seen |= set(run_both("balance", 1.0, 120, seed=seed))
        seen |= set(run_both("formation", 1.0, 120, seed=seed))
    assert {"cable_slack", "td_infeasible"} <= seen


def test_compiled_step_with_every_random_source() -> None:
    """Randomised physics (a new simulator each reset), wind, delayed actions."""
    run_both("balance", 0.5, 150, seed=4, **NOISY)


def test_offset_polar_rate_and_world_frame_interfaces() -> None:
    run_both("balance", 0.5, 80, seed=5, action_mode="offset")
    run_both("formation", 0.5, 80, seed=7, action_mode="polar_rate")
    run_both("formation", 0.5, 80, seed=6, action_frame="world")


def test_copies_step_on_their_own_data() -> None:
    """A pickled or deep-copied core steps its own ``MjData`` (the handles are remade),
    the same as the original, which is left alone."""
    core = TransportCore("balance", **NUMBA)
    core.reset(np.random.default_rng(0))
    actions = np.full((core.num_agents, 2), 0.2)
    for _ in range(3):
        core.step(actions)
    copies = [pickle.loads(pickle.dumps(core)), copy.deepcopy(core)]
    before = core.data.qpos.copy()
    stepped = []
    for clone in copies:
        assert clone.loop.sim.native.data_address != core.loop.sim.native.data_address
        stepped.append(clone.step(actions))
    assert np.array_equal(core.data.qpos, before)
    expected = core.step(actions)
    for outcome in stepped:
        assert_same_step(outcome, expected)


def test_vector_env_compiled_and_batched_ticks_agree() -> None:
    """The vector env's threaded compiled steps against its batched Python ticks."""
    envs = [CableTransportVectorEnv(3, "balance", num_threads=2, **NUMBA) for _ in range(2)]
    for core in envs[1].cores:
        core.loop.compiled_ticks = False
    rng = np.random.default_rng(0)
    for env in envs:
        env.reset(seed=7)
    for _ in range(40):
        actions = rng.uniform(-0.8, 0.8, envs[0].action_space.shape)
        (obs_a, rew_a, term_a, trunc_a, _), (obs_b, rew_b, term_b, trunc_b, _) = (
            env.step(actions) for env in envs
        )
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b)
        assert np.array_equal(term_a, term_b) and np.array_equal(trunc_a, trunc_b)
    for env in envs:
        env.close()


@pytest.fixture()
def sim() -> Simulator:
    return TransportCore("balance", **NUMBA).loop.sim


def stable_oracle(sim: Simulator) -> bool:
    """The stated rule, written out: every state entry finite, every speed at most
    MAX_SPEED, no bad-acceleration warning."""
    d = sim.data
    finite = bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
    slow = finite and bool(np.all(np.abs(d.qvel) <= MAX_SPEED))
    return slow and d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0


def test_stability_check_is_the_stated_rule(sim: Simulator) -> None:
    """NaN or inf state, a speed just above or at the limit, a bad-acceleration warning:
    the one check every tick path runs (``rcdpr_env.sim.ticks.is_stable``) against it."""
    assert sim.is_stable() and stable_oracle(sim)
    cases = [
        ("qvel", 0, MAX_SPEED),
        ("qvel", 3, -MAX_SPEED * (1 + 1e-12)),
        ("qvel", 5, np.nan),
        ("qpos", 2, np.inf),
        ("qpos", 9, np.nan),
    ]
    verdicts = []
    for field, i, value in cases:
        array = getattr(sim.data, field)
        old = array[i]
        array[i] = value
        assert sim.is_stable() == stable_oracle(sim), (field, value)
        verdicts.append(sim.is_stable())
        array[i] = old
    assert verdicts == [True, False, False, False, False]
    sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1
    assert not sim.is_stable() and not stable_oracle(sim)


def test_numpy_and_rigid_setups_tick_in_python() -> None:
    """The compiled step needs the compiled controller with the geometric attitude law
    and tension sensors; other set-ups keep the Python ticks (the numpy backend keeps
    the numpy readout too)."""
    numpy_core = TransportCore("balance", system_overrides=["backend=numpy"])
    assert not numpy_core.loop.compiled_ticks and not numpy_core.compiled_readout
    rigid = TransportCore("balance", system_overrides=["cable_model=rigid"])
    assert not rigid.loop.compiled_ticks

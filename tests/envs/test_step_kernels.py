"""The compiled per-step kernels against the numpy functions they replace on the hot path:
observations, measures and reward values (:func:`step_readout`), target rates.

Bit for bit where both sides do the same IEEE operations in the same order; within a few
ulp where numpy's transcendental functions (its own SIMD kernels, chosen by the CPU) or
OpenBLAS's products (kernels chosen by the CPU too) meet numba's libm calls and loops.
``make test`` runs the tests marked ``equivalence`` again with both held to the x86-64
baseline, as on a host without AVX2 or AVX-512.
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.core.geometry import exp_so3, rotation_error, segment_distances
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import (
    ObservationInputs,
    build_observations,
    observation_structure,
)
from rcdpr_env.envs.rewards import AGENT_TERMS, TERMS, RewardInputs
from rcdpr_env.envs.step_kernels import (
    OFFSET_MODE,
    OWN_VALUES,
    POLAR_RATE_MODE,
    READ_VALUES,
    step_readout,
    target_rates,
)
from rcdpr_env.envs.tasks import ACTION_MODES

from .env_testlib import TASKS

T_MIN, T_MAX = 0.5, 9.0
EPS = float(np.finfo(np.float64).eps)

INEXACT_OBSERVATIONS = ("payload_rot_err", "cable_dir", "neighbours")
"""The observation parts that the kernel and :func:`build_observations` do not compute
with the same operations: the rotation error (arctan2 and cos by numpy's SIMD kernels or
libm, ``R_d Rᵀ`` by numpy's OpenBLAS or scipy's, which numba calls) and the products with
the payload rotation (gemm in numpy's OpenBLAS, gemv in scipy's; each picks its kernels
by the CPU). Their float64 values lie a few ulp apart, which moves a float32 rounding by
one unit at most; every other part is the same differences, quotients and copies on
both sides."""


def assert_observations_match(compiled: np.ndarray, reference: np.ndarray, k: int) -> None:
    """The kernel's float64 observations against :func:`build_observations`' float32
    ones (``k`` neighbours): the same float32 values, within one unit of the last place
    in :data:`INEXACT_OBSERVATIONS`."""
    assert compiled.shape == reference.shape
    compiled, start = compiled.astype(np.float32), 0
    for name, size in observation_structure(k).items():
        part = (slice(None), slice(start, start + size))
        if name in INEXACT_OBSERVATIONS:
            np.testing.assert_array_max_ulp(compiled[part], reference[part], maxulp=1)
        else:
            np.testing.assert_array_equal(compiled[part], reference[part], err_msg=name)
        start += size


def random_state(rng: np.random.Generator, m: int, ties: bool, near_pi: bool) -> dict:
    """A step's end state; ``ties`` puts the drones on a regular polygon (equal distances
    to break by index), ``near_pi`` a rotation error of almost π."""
    if ties:
        angle = 2 * np.pi * np.arange(m) / m
        drone_pos = np.stack([np.cos(angle), np.sin(angle), np.full(m, 2.0)], axis=1)
    else:
        drone_pos = rng.normal(size=(m, 3))
    pay_rot = exp_so3(rng.normal(size=3))
    error = rng.normal(size=3)
    error *= (np.pi - 1e-4 if near_pi else rng.uniform(0, 0.5)) / np.linalg.norm(error)
    dirs = rng.normal(size=(m, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t_max = np.full(m, T_MAX)
    t_max[rng.integers(m)] = 2 * T_MIN  # a weakened drone's cable: bounds of its own
    return {
        "t_min": np.full(m, T_MIN),
        "t_max": t_max,
        "ref_pos": rng.normal(size=3),
        "ref_rot": exp_so3(error) @ pay_rot,
        "pay_pos": rng.normal(size=3),
        "pay_rot": pay_rot,
        "pay_twist": rng.normal(size=6),
        "cable_dirs": dirs,
        "attach_local": rng.normal(size=(m, 3)) * 0.2,
        "tension_cmd": rng.uniform(T_MIN, T_MAX, m),
        "tension_meas": rng.uniform(0.0, T_MAX, m),
        "goal": rng.normal(size=3),
        "rates": rng.normal(size=(m, 3)) * 0.3,
        "drone_pos": drone_pos,
        "action": rng.uniform(-1, 1, (m, 2)),
        "previous_action": rng.uniform(-1, 1, (m, 2)),
        "cable_distances": segment_distances(rng.normal(size=(m, 3)), rng.normal(size=(m, 3))),
    }


CASES = [
    (m, ties, near_pi, seed)
    for m in (3, 4, 8, 16)
    for ties in (False, True)
    for near_pi in (False, True)
    for seed in range(3)
]


@pytest.mark.equivalence
@pytest.mark.parametrize(("m", "ties", "near_pi", "seed"), CASES)
def test_step_readout_is_the_numpy_readout(m: int, ties: bool, near_pi: bool, seed: int) -> None:
    rng = np.random.default_rng(seed)
    s = random_state(rng, m, ties, near_pi)
    neighbours, safe, max_rate = min(3, m - 1), 0.9, 0.5
    obs, pos_err, rot_err, rot_norm, distances, values, *own = step_readout(
        s["ref_pos"], s["ref_rot"], s["pay_pos"], s["pay_rot"], s["pay_twist"],
        s["cable_dirs"], s["attach_local"], s["tension_cmd"], s["tension_meas"], s["t_min"],
        s["t_max"], s["goal"], s["rates"], max_rate, s["drone_pos"], s["action"],
        s["previous_action"],
        neighbours, safe, s["cable_distances"],
    )  # fmt: skip

    expected_rot = rotation_error(s["ref_rot"], s["pay_rot"])
    np.testing.assert_allclose(rot_err, expected_rot, rtol=0, atol=1e-12)
    assert rot_norm == pytest.approx(np.linalg.norm(expected_rot), abs=1e-12)
    assert pos_err == pytest.approx(np.linalg.norm(s["ref_pos"] - s["pay_pos"]), abs=1e-15)
    expected_d = np.linalg.norm(s["drone_pos"][:, None] - s["drone_pos"][None], axis=-1)
    np.fill_diagonal(expected_d, np.inf)
    # Squares, two additions in order and a square root on both sides: bit for bit.
    np.testing.assert_array_equal(distances, expected_d)

    x = ObservationInputs(
        payload_pos_err=s["ref_pos"] - s["pay_pos"],
        payload_rot=s["pay_rot"],
        payload_rot_err=expected_rot,
        payload_twist=s["pay_twist"],
        cable_dirs=s["cable_dirs"],
        attach_local=s["attach_local"],
        tension_cmd=s["tension_cmd"],
        tension_meas=s["tension_meas"],
        t_min=s["t_min"],
        t_max=s["t_max"],
        goal=s["goal"],
        rates=s["rates"],
        max_rate=max_rate,
        drone_pos=s["drone_pos"],
        drone_distances=expected_d,
        last_action=s["action"],
    )
    assert_observations_match(obs, build_observations(x, neighbours), neighbours)

    r = RewardInputs(
        tension_cmd=s["tension_cmd"],
        t_min=s["t_min"],
        t_max=s["t_max"],
        formation_error=0.0,
        drone_distances=expected_d,
        safe_distance=safe,
        cable_distances=s["cable_distances"],
        position_error=float(np.linalg.norm(s["ref_pos"] - s["pay_pos"])),
        rotation_error=float(np.linalg.norm(expected_rot)),
        action=s["action"],
        previous_action=s["previous_action"],
    )
    for name, value in zip(READ_VALUES, values, strict=True):
        assert value == pytest.approx(TERMS[name](r), rel=1e-12, abs=1e-12), name
    for name, value in zip(OWN_VALUES, own, strict=True):
        np.testing.assert_allclose(value, AGENT_TERMS[name](r), rtol=1e-12, atol=1e-12)


def test_nearest_neighbours_break_ties_by_index() -> None:
    """On a square every drone has two neighbours at the same distance: the one with the
    lower index comes first, as numpy's stable argsort orders them."""
    s = random_state(np.random.default_rng(0), 4, ties=True, near_pi=False)
    obs = step_readout(
        s["ref_pos"], s["ref_rot"], s["pay_pos"], np.eye(3), s["pay_twist"], s["cable_dirs"],
        s["attach_local"], s["tension_cmd"], s["tension_meas"], s["t_min"], s["t_max"],
        s["goal"],
        s["rates"], 0.5, s["drone_pos"], s["action"], s["previous_action"], 3, 0.9,
        s["cable_distances"],
    )[0]  # fmt: skip
    first = obs[0, 30:33]  # drone 0's nearest: drones 1 and 3 tie, drone 1 first
    np.testing.assert_allclose(first, s["drone_pos"][1] - s["drone_pos"][0], atol=1e-15)


def test_kernel_mode_numbers_are_the_action_mode_indices() -> None:
    assert (ACTION_MODES.index("offset"), ACTION_MODES.index("polar_rate")) == (
        OFFSET_MODE,
        POLAR_RATE_MODE,
    )


@pytest.mark.equivalence
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_target_rates_are_the_numpy_ones(mode: str) -> None:
    """Random cable directions, the vertical (tangent-basis fallback) among them.

    The rate interface is products, differences and square roots on both sides, in the
    same order: bit for bit. The others take sin and cos (offset) or arctan2
    (polar_rate), numpy's SIMD kernels against libm, which may differ by an ulp. In
    ``offset`` that moves each entry of the unit target direction by a few eps, and
    ω = offset_gain · n × target (capped) by a few eps · offset_gain: 8 here. In
    ``polar_rate`` the azimuth error e = target − arctan2(n_y, n_x), up to
    2π + max_offset / 0.1 before it is wrapped, moves by an ulp of arctan2 and one of e,
    at most 2 eps · |e|, and ω by offset_gain times that.
    """
    core = TransportCore("balance", action_mode=mode, action_frame="world")  # n as given
    rng = np.random.default_rng(1)
    task = core.task
    atol = {
        "rate": 0.0,
        "offset": 8 * EPS * task.offset_gain,
        "polar_rate": 2 * EPS * task.offset_gain * (2 * np.pi + task.max_offset / 0.1),
    }[mode]
    for i in range(200):
        n = rng.normal(size=(core.num_agents, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        if i % 4 == 0:
            n[0] = [0.0, 0.0, 1.0]
            n[1] = [1e-9, 0.0, -1.0]
        actions = rng.uniform(-1, 1, (core.num_agents, 2))
        rest = core.actions
        compiled = target_rates(
            n, actions, ACTION_MODES.index(mode), rest.rest_polar, rest.rest_azimuth,
            task.max_offset, task.offset_gain, task.max_rate,
        )  # fmt: skip
        core.compiled_readout = False
        np.testing.assert_allclose(
            compiled, core.actions.target_rates(n, actions), rtol=0, atol=atol
        )


@pytest.mark.equivalence
@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("overrides", [{}, {"agent_reward": "local", "action_mode": "offset"}])
def test_compiled_readout_episode_is_the_numpy_one(task: str, overrides: dict) -> None:
    """Whole env rollouts: the same observations (as in :func:`assert_observations_match`),
    rewards and every info entry to 1e-12, the same terminations.

    That is in the rate interface, whose target rates are the same operations on both
    sides, so that both rollouts are one trajectory and only the readouts differ. The
    offset interface's take sin and cos (see :func:`test_target_rates_are_the_numpy_ones`):
    where numpy's and libm's differ by an ulp, the closed loop carries that on. Rollouts
    whose every target rate was nudged by up to 2 ulp either way ended up to 1.2e-10 apart
    in the info and 6e-12 in the reward after 150 steps, hence 1e-9 there, on observations
    too (with a float32 unit of the last place, rtol).
    """
    numba = {"system_overrides": ["backend=numba"]}  # also under RCDPR_BACKEND=numpy
    compiled, reference = (
        TransportCore(task, **numba, **overrides),
        TransportCore(task, **numba, **overrides),
    )
    assert compiled.compiled_readout
    reference.compiled_readout = False
    one_trajectory = compiled.task.action_mode == "rate"
    atol = 1e-12 if one_trajectory else 1e-9
    k = compiled.task.neighbours

    def assert_same_observations(a: np.ndarray, b: np.ndarray) -> None:
        if one_trajectory:
            assert_observations_match(a, b, k)
        else:
            np.testing.assert_allclose(a, b, rtol=np.finfo(np.float32).eps, atol=atol)

    rng = np.random.default_rng(3)
    for seed in (5, 6):
        obs_a, _ = compiled.reset(np.random.default_rng(seed))
        obs_b, _ = reference.reset(np.random.default_rng(seed))
        assert_same_observations(obs_a, obs_b)
        for _ in range(150):
            actions = rng.uniform(-0.6, 0.6, (compiled.num_agents, 2))
            a, b = compiled.step(actions), reference.step(actions)
            assert_same_observations(a.observations, b.observations)
            assert a.reward == pytest.approx(b.reward, abs=atol)
            assert a.terminated == b.terminated
            for key in a.info:
                np.testing.assert_allclose(a.info[key], b.info[key], rtol=0, atol=atol)
            if a.terminated:
                break

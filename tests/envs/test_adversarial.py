"""Bad input, by class, each fixed at its root and held by a property test.

* Time constants and rates against the step they are integrated with: a setting the
  integrator cannot follow is refused at construction naming the field, and what is
  accepted never yields a non-finite observation; the wind is integrated exactly, so its
  statistics do not depend on the step.
* Types at every face: wrongly typed actions or seeds raise ``ValueError`` with a clear
  message at the Gymnasium, PettingZoo (parallel and AEC) and vector faces alike.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rcdpr_env
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.disturbances import Disturbances
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_env.validation import ConfigError

M = 4  # small teams: fast
SMALL = {"num_drones": M}


# ---------------------------------------------------------------- time constants
CONTROL_DT = 0.01  # the default system's


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tau=st.one_of(st.floats(1e-9, 0.02), st.floats(0.02, 1.0)),
    ticks=st.integers(1, 8),
    gain=st.one_of(st.floats(1e-3, 12.5), st.floats(12.5, 100.0)),
)
def test_what_the_step_cannot_follow_is_refused_naming_the_field(
    tau: float, ticks: int, gain: float
) -> None:
    """Refused exactly when the rate filter's step is above τ / 2 or one env step of the
    offset law would turn a cable past its target, naming that setting."""
    too_fast = tau < 2 * CONTROL_DT - 1e-12
    too_stiff = gain * CONTROL_DT * ticks > 1.0 + 1e-12
    settings_ = {"action_time_constant": tau, "control_ticks_per_step": ticks, "offset_gain": gain}
    if not (too_fast or too_stiff):
        TransportCore("balance", **settings_, **SMALL)
        return
    with pytest.raises(ConfigError) as err:
        TransportCore("balance", **settings_, **SMALL)
    assert err.value.path == ("task.action_time_constant" if too_fast else "task.offset_gain")


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tau=st.floats(0.02, 1.0),
    ticks=st.integers(1, 8),
    gain_share=st.floats(0.01, 1.0),
    mode=st.sampled_from(["rate", "offset", "polar_rate"]),
)
def test_what_is_accepted_runs_finite_with_bounded_rates(
    tau: float, ticks: int, gain_share: float, mode: str
) -> None:
    gain = gain_share / (CONTROL_DT * ticks)
    core = TransportCore(
        "balance",
        action_time_constant=tau,
        control_ticks_per_step=ticks,
        offset_gain=gain,
        action_mode=mode,
        **SMALL,
    )
    core.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(15):
        out = core.step(rng.uniform(-1, 1, (M, 2)))
        assert np.isfinite(out.observations).all()
        assert np.all(np.abs(core.rates.rate) <= 2.0 * core.task.max_rate)  # no ringing up
        if out.terminated:
            break


@pytest.mark.parametrize("mode", ["offset", "polar_rate"])
def test_the_limits_themselves_run(mode: str) -> None:
    """τ = 2 control_dt and offset_gain = 1 / step_dt, the largest accepted, with full
    actions: finite, bounded rates."""
    core = TransportCore(
        "balance", action_time_constant=0.02, offset_gain=20.0, action_mode=mode, **SMALL
    )
    core.reset(np.random.default_rng(0))
    rng = np.random.default_rng(2)
    for _ in range(40):
        out = core.step(rng.choice([-1.0, 1.0], (M, 2)))
        assert np.isfinite(out.observations).all()
        assert np.all(np.abs(core.rates.rate) <= 2.0 * core.task.max_rate)
        if out.terminated:
            break


def test_the_old_failure_is_refused_naming_the_field() -> None:
    """``action_time_constant=1e-9`` used to divide by zero inside the compiled tick."""
    with pytest.raises(ConfigError, match=r"action_time_constant: must be >= 2 x control_dt"):
        TransportCore("balance", action_time_constant=1e-9)


class _Sink:
    """Collects the forces the wind applies (a stand-in for the simulator)."""

    time = 0.0  # the task schedules no forces of its own

    def __init__(self) -> None:
        self.samples: list[np.ndarray] = []

    def apply_forces(self, payload: np.ndarray, drones: np.ndarray) -> None:
        self.samples.append(np.vstack([payload, drones]).copy())


@pytest.mark.parametrize("tau", [1e-4, 0.0125, 0.05, 1.0])
def test_wind_keeps_its_stated_statistics_whatever_its_time_constant(tau: float) -> None:
    """Stationary std ``wind_force_std`` and lag-one correlation ``exp(-dt/τ)`` for any τ,
    also τ far below the env step (where an Euler step of the same process diverges)."""
    task = TransportCore("balance", wind_force_std=0.3, wind_time_constant=tau, **SMALL)
    dt = task.step_dt
    wind = Disturbances(task.task, task.system, task.scene, dt)
    sink, rng = _Sink(), np.random.default_rng(0)
    for _ in range(6000):
        wind.blow(rng, sink)  # type: ignore[arg-type]
    x = np.array(sink.samples)[1000:].reshape(5000, -1)
    assert np.all(np.isfinite(x))
    assert x.std() == pytest.approx(0.3, rel=0.05)
    lag = np.mean([np.corrcoef(x[:-1, j], x[1:, j])[0, 1] for j in range(x.shape[1])])
    assert lag == pytest.approx(math.exp(-dt / tau), abs=0.03)


# ---------------------------------------------------------------- types at the faces
BAD_ACTIONS = [None, "a", {"x": 1}, [], [[1.0], [2.0, 3.0]], object(), 1j, np.full(2 * M, "x")]
BAD_SEEDS = [-1, 1.5, "3", True, np.bool_(False), object(), np.float64(2.0)]
GOOD_SEEDS = [None, 0, 3, np.int64(3), np.uint8(7)]


def _faces() -> dict[str, Any]:
    return {
        "gym": gymnasium.make("rcdpr_env/CableTransport-v0", **SMALL),
        "parallel": rcdpr_env.parallel_env(**SMALL),
        "vector": CableTransportVectorEnv(2, **SMALL, num_threads=1),
    }


@pytest.fixture(scope="module")
def faces():
    made = _faces()
    yield made
    for env in made.values():
        env.close()


@pytest.mark.parametrize("seed", GOOD_SEEDS)
def test_integer_seeds_of_any_integer_type_are_accepted(faces: dict, seed: object) -> None:
    for env in faces.values():
        env.reset(seed=seed)
    if seed is not None:  # the same seed, whatever its integer type, gives the same episode
        a, _ = faces["gym"].reset(seed=seed)
        b, _ = faces["gym"].reset(seed=int(seed))  # type: ignore[call-overload]
        assert np.array_equal(a, b)


@pytest.mark.parametrize("seed", BAD_SEEDS, ids=lambda seed: type(seed).__name__)
def test_a_bad_seed_raises_value_error_at_every_face(faces: dict, seed: object) -> None:
    for env in faces.values():
        with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
            env.reset(seed=seed)
    aec = rcdpr_env.env(**SMALL)
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        aec.reset(seed=seed)  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bad=st.sampled_from(BAD_ACTIONS), slot=st.integers(0, M - 1))
def test_a_badly_typed_action_raises_value_error_at_every_face(bad: object, slot: int) -> None:
    gym_env, parallel, vector = (
        gymnasium.make("rcdpr_env/CableTransport-v0", **SMALL).unwrapped,
        rcdpr_env.parallel_env(**SMALL),
        CableTransportVectorEnv(2, **SMALL, num_threads=1),
    )
    gym_env.reset(seed=0)
    parallel.reset(seed=0)
    vector.reset(seed=0)
    with pytest.raises(ValueError):
        gym_env.step(bad)
    with pytest.raises(ValueError):
        parallel.step(bad)  # not even a dict
    actions: dict[str, Any] = {agent: np.zeros(2) for agent in parallel.agents}
    actions[parallel.agents[slot]] = bad
    with pytest.raises(ValueError, match=parallel.agents[slot]):
        parallel.step(actions)
    with pytest.raises(ValueError):
        vector.step(bad)
    vector.close()


def test_face_arguments_are_checked_as_config_integers() -> None:
    """``num_envs``, ``max_episode_steps``, ``num_threads``: the same integer rule as every
    config integer (no strings, no fractions, no bools), naming the argument."""
    for kwargs, path in [
        ({"num_envs": "2"}, "num_envs"),
        ({"num_envs": 1.5}, "num_envs"),
        ({"max_episode_steps": True}, "max_episode_steps"),
        ({"num_threads": 0}, "num_threads"),
    ]:
        with pytest.raises(ConfigError) as err:
            CableTransportVectorEnv(**{"num_envs": 1, **kwargs}, **SMALL)
        assert err.value.path == path
    with pytest.raises(ConfigError, match="max_episode_steps"):
        rcdpr_env.parallel_env(max_episode_steps="10", **SMALL)

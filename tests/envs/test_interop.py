"""What RL clients rely on beyond the API checks: copies that continue exactly, Python's
``TypeError`` for unknown keywords, ids that work in a fresh process, a Python error
(not a dead process) for a viewer without a display, a clean failed vector-env
construction, and PettingZoo's AEC factory and ``max_cycles``."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
from typing import Any

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import api_test

import rcdpr_env
from rcdpr_env import ENV_ID
from rcdpr_env.config import default_backend
from rcdpr_env.envs import CableTransportEnv
from rcdpr_env.validation import ConfigError, UnknownKeyError
from tests.envs.env_testlib import assert_same, check_info

M = 8
# The compiled backend copies bit for bit; the numpy reference rebuilds its OSQP
# workspaces, whose adapted step sizes are not restored (tension.OsqpTensionSolver).
EXACT = default_backend() == "numba"


def _close(a: Any, b: Any) -> None:
    if EXACT:
        assert_same(a, b)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _close(a[key], b[key])
    elif isinstance(a, (np.ndarray, float)) and not isinstance(a, bool):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    else:
        assert a == b


def _run_gym(env: Any, actions: np.ndarray) -> list[Any]:
    return [env.step(a) for a in actions]


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_gym_env_copy_continues_like_the_original(how: str) -> None:
    env = gymnasium.make(ENV_ID, task="gap")
    env.reset(seed=3)
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (30, 2 * M)).astype(np.float32)
    _run_gym(env, actions[:10])
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    ours, theirs = _run_gym(env, actions[10:]), _run_gym(twin, actions[10:])
    for a, b in zip(ours, theirs, strict=True):
        _close(a[0], b[0])
        _close(float(a[1]), float(b[1]))
        assert a[2:4] == b[2:4]
        _close(a[4], b[4])
    # The copy resets like a fresh env with the same seed.
    assert_same(twin.reset(seed=5)[0], gymnasium.make(ENV_ID, task="gap").reset(seed=5)[0])


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_parallel_env_copy_continues_like_the_original(how: str) -> None:
    env = rcdpr_env.parallel_env(task="formation")
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    actions = [
        {agent: rng.uniform(-0.5, 0.5, 2).astype(np.float32) for agent in env.possible_agents}
        for _ in range(20)
    ]
    for a in actions[:5]:
        env.step(a)
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    for a in actions[5:]:
        ours, theirs = env.step(a), twin.step(a)
        for x, y in zip(ours, theirs, strict=True):
            _close(x, y)
    _close(env.state(), twin.state())


def test_copy_of_a_rendering_env_opens_its_own_renderer() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = CableTransportEnv("balance", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    twin = copy.deepcopy(env)
    assert twin.core._renderer is None  # not shared with the original
    assert_same(twin.render(), frame)
    env.close()
    twin.close()


# ---------------------------------------------------------------------- unknown keywords
def test_unknown_keyword_is_a_type_error_naming_the_field() -> None:
    with pytest.raises(
        TypeError, match=r"task\.frameskip: unknown key 'frameskip', an unexpected keyword argument"
    ):
        gymnasium.make(ENV_ID, frameskip=4)
    with pytest.raises(UnknownKeyError, match=r"task\.frameskip") as raised:
        rcdpr_env.parallel_env(frameskip=4)
    assert isinstance(raised.value, ConfigError) and isinstance(raised.value, TypeError)
    # Nested unknown keys keep their dotted path.
    with pytest.raises(TypeError, match=r"task\.reward_weights\.speed: unknown key"):
        CableTransportEnv("balance", reward_weights={"speed": 1.0})
    # A bad value is not a TypeError: only unknown names are.
    with pytest.raises(ConfigError) as bad_value:
        CableTransportEnv("balance", max_rate=-1.0)
    assert not isinstance(bad_value.value, TypeError)


# ---------------------------------------------------------------------- fresh processes
def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {**os.environ, **env}
    for key in [k for k, v in env.items() if v == ""]:
        environ.pop(key)
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=300
    )


def test_module_qualified_id_works_in_a_process_that_never_imported_the_package() -> None:
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('rcdpr_env:rcdpr_env/CableTransport-v0', task='balance')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, env.spec.max_episode_steps)\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"({M * 36},) 400"


def test_human_mode_without_display_raises_instead_of_ending_the_process() -> None:
    code = (
        "import gymnasium, rcdpr_env\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "env = gymnasium.make(rcdpr_env.ENV_ID, task='balance')\n"
        "try:\n"
        "    check_env(env.unwrapped)\n"
        "except RuntimeError as exc:\n"
        "    print('RuntimeError:', exc)\n"
    )
    result = _python(code, DISPLAY="", WAYLAND_DISPLAY="")
    assert result.returncode == 0, result.stderr
    assert "RuntimeError: render_mode='human' needs a display" in result.stdout
    with pytest.MonkeyPatch.context() as patch:
        patch.delenv("DISPLAY", raising=False)
        patch.delenv("WAYLAND_DISPLAY", raising=False)
        patch.setattr(sys, "platform", "linux")
        with pytest.raises(RuntimeError, match="needs a display"):
            rcdpr_env.parallel_env(render_mode="human")


def test_failed_vector_env_construction_leaves_nothing_on_stderr() -> None:
    code = (
        "import gc, gymnasium, rcdpr_env\n"
        "try:\n"
        "    gymnasium.make_vec(rcdpr_env.ENV_ID, num_envs=2, max_rate=-1.0)\n"
        "except ValueError as exc:\n"
        "    print(type(exc).__name__)\n"
        "gc.collect()\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ConfigError"
    assert "AttributeError" not in result.stderr and "Exception ignored" not in result.stderr


# ---------------------------------------------------------------------- PettingZoo
def test_aec_factory_passes_pettingzoo_api_test() -> None:
    env = rcdpr_env.env(task="balance", max_cycles=20)
    api_test(env, num_cycles=5)
    env.reset(seed=0)
    agent = env.agent_selection
    _, _, _, _, info = env.last()
    check_info({k: v for k, v in info.items() if k != "agent_index"}, M)
    assert agent == "drone_0"


def test_max_cycles_is_the_episode_limit() -> None:
    env = rcdpr_env.parallel_env(task="balance", max_cycles=3)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        *_, truncations, _ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        steps += 1
    assert steps == 3 and all(truncations.values())
    assert rcdpr_env.parallel_env(max_cycles=7, max_episode_steps=7).max_episode_steps == 7
    with pytest.raises(ConfigError, match="max_cycles: is an alias of max_episode_steps"):
        rcdpr_env.parallel_env(max_cycles=3, max_episode_steps=5)
    with pytest.raises(ConfigError, match="max_episode_steps: must be an integer >= 1"):
        rcdpr_env.parallel_env(max_cycles=0)

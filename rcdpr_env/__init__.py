"""rcdpr-env: quadrotors carrying a cable-suspended payload, as Gymnasium / PettingZoo envs.

Importing the package registers ``rcdpr_env/CableTransport-v0`` with Gymnasium (the
environment classes are imported only when an env is made)::

    import gymnasium
    import rcdpr_env

    env = gymnasium.make("rcdpr_env/CableTransport-v0", task="balance")
    vec = gymnasium.make_vec("rcdpr_env/CableTransport-v0", num_envs=16)  # batched
    par = rcdpr_env.parallel_env(task="gap")
    aec = rcdpr_env.env(task="gap")  # PettingZoo AEC

In a process that has not imported ``rcdpr_env`` (a remote worker, a CLI given an env
id), the module-qualified id ``"rcdpr_env:rcdpr_env/CableTransport-v0"`` imports it
first: Gymnasium 1.x has no plugin entry points that would register it unasked.

Rendering headless: MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first
imported, and its default (GLFW) needs a display. Imported before MuJoCo on a Linux
machine with no display and ``MUJOCO_GL`` unset, this package sets ``MUJOCO_GL=egl``, so
``render_mode="rgb_array"`` works headless; otherwise the renderer refuses with one clear
error instead of letting GLFW abort the process (:mod:`rcdpr_env.sim.render`).
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Any

import gymnasium

if TYPE_CHECKING:
    from pettingzoo import AECEnv

    from rcdpr_env.envs.parallel_env import CableTransportParallelEnv

__version__ = "0.1.0"

if (
    sys.platform.startswith("linux")
    and "MUJOCO_GL" not in os.environ
    and "mujoco" not in sys.modules
    and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
):
    os.environ["MUJOCO_GL"] = "egl"  # GLFW, the default, cannot open a context here

ENV_ID = "rcdpr_env/CableTransport-v0"
MAX_EPISODE_STEPS = 400  # 20 s at 20 Hz

if ENV_ID not in gymnasium.envs.registry:  # importlib.reload must not register twice
    gymnasium.register(
        id=ENV_ID,
        entry_point="rcdpr_env.envs.gym_env:CableTransportEnv",
        vector_entry_point="rcdpr_env.envs.vector_env:CableTransportVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )


def parallel_env(task: str | None = None, **overrides: Any) -> CableTransportParallelEnv:
    """The PettingZoo Parallel env of ``task`` (None: the default task); ``render_mode``,
    ``max_episode_steps`` and every :class:`rcdpr_env.envs.tasks.TaskConfig` field are
    accepted as keywords."""
    from rcdpr_env.envs.parallel_env import CableTransportParallelEnv

    return CableTransportParallelEnv(task, **overrides)


def env(task: str | None = None, **overrides: Any) -> AECEnv:
    """The PettingZoo AEC env of ``task``: :func:`parallel_env` through PettingZoo's
    ``parallel_to_aec`` (drones act in turn; the physics step runs after the last)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(task, **overrides))


__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "__version__", "env", "parallel_env"]

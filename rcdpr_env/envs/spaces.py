"""What the three faces (Gymnasium, PettingZoo, vector) share: spaces, names, argument checks.

Every face checks what a user hands it here, before the transport core sees it, so that
a wrongly typed action, seed or argument raises one clear error whatever the face:
``ValueError`` for actions and seeds (with the face's own wording of the shape),
:class:`~rcdpr_env.validation.ConfigError` naming the argument for constructor arguments.
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.observations import OBS_LIMIT, observation_structure

if TYPE_CHECKING:
    from rcdpr_env.envs.core import TransportCore

ACTION_DIM = 2
"""Entries of one drone's action: the two rates of its cable in the tangent plane."""

RENDER_MODES = ("human", "rgb_array")


def agent_name(i: int) -> str:
    """PettingZoo name of drone i."""
    return f"drone_{i}"


def real_actions(actions: Any, what: str = "actions") -> Array:
    """``actions`` as a float array; ``None``, complex, string or object entries raise
    ``ValueError`` (NumPy would drop an imaginary part with only a warning)."""
    if actions is None:
        raise ValueError(f"{what} must be real numbers, got None")
    try:
        raw = np.asarray(actions)
    except ValueError as err:  # ragged nested sequences
        raise ValueError(f"{what} must be a rectangular array of numbers: {err}") from None
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"{what} must be real numbers, got dtype {raw.dtype}")
    return raw.astype(float, copy=False)


def check_seed(seed: object) -> int | None:
    """``seed`` as a Python int (None stays None): an int or NumPy integer >= 0, not a bool."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed}")
    return int(seed)


def has_display() -> bool:
    """Whether a window can open: always off Linux; on Linux an X11 or Wayland display."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_render_mode(render_mode: str | None) -> None:
    """``render_mode`` must be ``None`` or one of :data:`RENDER_MODES`; ``human`` a display.

    Without a display MuJoCo's viewer (GLFW) would end the process when it first
    renders (e.g. under Gymnasium's ``check_env``), so the env refuses at construction.
    """
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    if render_mode == "human" and not has_display():
        raise RuntimeError(
            "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is unset); "
            "headless, use render_mode='rgb_array' with MUJOCO_GL=egl"
        )


def agent_spaces(obs_dim: int) -> tuple[spaces.Box, spaces.Box]:
    """One drone's action ``(2,)`` and observation ``(obs_dim,)`` spaces."""
    action = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
    observation = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (obs_dim,), np.float32)
    return action, observation


def team_spaces(num_agents: int, obs_dim: int) -> tuple[spaces.Box, spaces.Box]:
    """Flat action ``(2m,)`` and observation ``(m · obs_dim,)`` spaces of one team."""
    action = spaces.Box(-1.0, 1.0, (ACTION_DIM * num_agents,), np.float32)
    observation = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (num_agents * obs_dim,), np.float32)
    return action, observation


class CoreFace:
    """What the Gymnasium and PettingZoo faces expose of their one transport core
    (``self.core``): the MuJoCo handles, the observation's structure, render and close."""

    core: TransportCore

    @property
    def model(self) -> Any:
        """The MuJoCo ``MjModel`` of the current episode."""
        return self.core.model

    @property
    def data(self) -> Any:
        """The MuJoCo ``MjData`` of the current episode."""
        return self.core.data

    @property
    def observation_structure(self) -> dict[str, int]:
        """Parts of one drone's observation row, name -> size, in order (a flat team
        observation is the m rows, drone 0 first), as Gymnasium v5's MuJoCo envs give it."""
        return observation_structure(self.core.task.neighbours)

    def render(self) -> NDArray[np.uint8] | None:
        """An ``(H, W, 3)`` uint8 frame (``rgb_array``), a viewer sync (``human``) or None."""
        return self.core.render()

    def close(self) -> None:
        """Release rendering resources (safe to call twice)."""
        self.core.close()

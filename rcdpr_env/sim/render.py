"""Offscreen rendering of the team, cables coloured by tension (headless: ``MUJOCO_GL=egl``)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from rcdpr_env.core.geometry import Array


def tension_colours(tensions: Array, t_min: float, t_max: float) -> Array:
    """RGBA per cable: blue near t_min, red near t_max, grey when slack (≈ 0)."""
    u = np.clip((tensions - t_min) / (t_max - t_min), 0.0, 1.0)[:, None]
    rgba = np.concatenate([u, 0.2 * np.ones_like(u), 1.0 - u, np.ones_like(u)], axis=1)
    rgba[tensions < 0.5 * t_min] = [0.6, 0.6, 0.6, 1.0]
    return rgba


class FrameRenderer:
    """Renders RGB frames from the model's ``track`` camera."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480) -> None:
        self.model = model
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")

    def render(
        self,
        data: mujoco.MjData,
        tensions: Array | None = None,
        t_min: float = 0.0,
        t_max: float = 1.0,
    ) -> Array:
        """One ``(height, width, 3)`` uint8 frame; cables coloured when tensions are given."""
        if tensions is not None:
            self.model.tendon_rgba[:] = tension_colours(tensions, t_min, t_max)
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        self.renderer.close()


def write_video(frames: list[Array], path: Path, fps: float) -> Path:
    """Encode frames as an H.264 MP4 with imageio-ffmpeg."""
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(
        path, fps=fps, codec="libx264", quality=7, macro_block_size=8
    ) as writer:
        for frame in frames:
            writer.append_data(frame)
    return path

"""Offscreen MuJoCo frames and their files: a renderer where OpenGL allows, a following camera, videos and images.

Light on purpose (mujoco, numpy, imageio): ``vmts play`` and ``vmts depth`` use it, and so do
``vmts sim2sim`` and ``vmts sim-robot``, which must not import the training env to draw a frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from vmts.outputs import atomic_write


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer | None:
    """An offscreen renderer of ``width`` x ``height`` pixels, or None (with a note) where OpenGL is missing."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no GL platform: fall back to plots
        print(f"offscreen rendering unavailable ({type(exc).__name__}: {exc})")
        return None


def render_following(
    renderer: mujoco.Renderer,
    data: mujoco.MjData,
    distance_m: float = 2.2,
    azimuth_deg: float = 120.0,
    elevation_deg: float = -15.0,
    below_base_m: float = 0.25,
) -> np.ndarray:
    """[H, W, 3] frame of a free camera that looks at a point ``below_base_m`` under the robot's base."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = data.qpos[:3] - np.array([0.0, 0.0, below_base_m])
    cam.distance, cam.azimuth, cam.elevation = distance_m, azimuth_deg, elevation_deg
    renderer.update_scene(data, camera=cam)
    return renderer.render().copy()


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> Path:
    """Write [H, W, 3] uint8 frames as an .mp4 (ffmpeg, sides padded to multiples of 8) or .gif, atomically."""
    import imageio.v2 as imageio

    def write(tmp: Path) -> None:
        save: Any = imageio.mimsave  # its stubs know no per-format keywords (fps, macro_block_size)
        if tmp.suffix.lower() == ".gif":
            save(tmp, frames, fps=fps)
        else:
            save(tmp, [_pad8(f) for f in frames], fps=fps, macro_block_size=1)

    return atomic_write(path, write)


def write_image(path: Path, image: np.ndarray) -> Path:
    """Write an [H, W, 3] uint8 image (format from the suffix), atomically."""
    import imageio.v2 as imageio

    return atomic_write(path, lambda tmp: imageio.imwrite(tmp, image))


def _pad8(frame: np.ndarray) -> np.ndarray:
    """Pad a frame with black to sides that are multiples of 8 (what video codecs want)."""
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, -h % 8), (0, -w % 8), (0, 0)))

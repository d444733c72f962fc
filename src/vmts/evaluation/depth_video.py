"""``vmts depth``: a rollout on terrain, writing the depth images beside the rendered scene.

Like the paper's simulation figure: the left half of each frame is the scene (offscreen MuJoCo),
the right half the student's depth image (z-depth, colour-mapped, near = bright). One colour scale
serves the whole rollout: the 1st to 99th percentile of the depths the camera saw (pixels without a
return excluded), so that a step edge a few centimetres deep shows as a change of colour instead of a
gradient over the camera's full range. Without an offscreen renderer only the depth images are
written. The ``_strip.png`` beside the video is a depth + action strip: four frames in a row with the
depth's colour bar (metres) above the policy's six actions and the feet's heights above the ground
over the rollout, the four frames' times marked.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import torch

from vmts.envs.config import EnvCfg
from vmts.envs.locomotion import LocomotionEnv
from vmts.errors import ConfigError
from vmts.evaluation.play import _render, check_recording
from vmts.evaluation.policy import make_policy, single_robot_setup
from vmts.evaluation.video import make_renderer, write_image, write_video
from vmts.outputs import VIDEO_SUFFIXES, check_output
from vmts.sim.scene import OFFSCREEN_MAX
from vmts.terrain import TERRAIN_TYPES

if TYPE_CHECKING:
    from matplotlib.backends.backend_agg import FigureCanvasAgg


@dataclass
class DepthVideoCfg:
    """``vmts depth``: record the depth camera during a rollout."""

    checkpoint: str = ""
    """Policy to run; empty = the zero-action (standing) robot."""
    terrain_type: str = "stairs_down"
    """Tile type the robot walks on."""
    level: int = 4
    """Difficulty level of the tile."""
    duration_s: float = 4.0
    command: tuple[float, float, float] = (0.4, 0.0, 0.0)
    """Fixed (v_x, v_y, yaw rate) command."""
    output: str = "logs/depth.mp4"
    """Video path; ``_strip.png`` is written beside it."""
    height: int = 240
    """Frame height in pixels (the depth image is scaled to it)."""
    seed: int = 0


DEPTH_CMAP = "magma_r"
"""Colour map of the depth images: near = bright."""


def depth_range_m(depths_m: list[np.ndarray], far_m: float) -> tuple[float, float]:
    """(near, far) of the colour scale: the 1st and 99th percentile of the depths below ``far_m``.

    Falls back to ``(0, far_m)`` when no pixel has a return; the span is at least 5 cm.
    """
    seen = np.concatenate([d[d < far_m].ravel() for d in depths_m]) if depths_m else np.zeros(0)
    if seen.size == 0:
        return 0.0, far_m
    lo, hi = (float(v) for v in np.percentile(seen, [1, 99]))
    return lo, max(hi, lo + 0.05)


def colorize_depth(depth_m: np.ndarray, near_m: float, far_m: float, height: int) -> np.ndarray:
    """[h, w] z-depth (m) -> [H, W, 3] uint8: ``near_m`` brightest, ``far_m`` and beyond darkest.

    The image is scaled up by an integer factor to about ``height`` rows.
    """
    import matplotlib

    t = np.clip((depth_m - near_m) / (far_m - near_m), 0.0, 1.0)
    img = matplotlib.colormaps[DEPTH_CMAP](t)[..., :3]
    scale = max(1, height // depth_m.shape[0])
    img = np.kron(img, np.ones((scale, scale, 1)))
    return (img * 255).astype(np.uint8)


def action_strip(
    frames: list[np.ndarray],
    times_s: list[float],
    dt: float,
    actions: list[list[float]],
    feet_m: list[list[float]],
    title: str,
    depth_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """[H, W, 3] image: the frames in a row above the actions and foot clearances, frame times marked.

    ``depth_range`` (near, far) in metres adds the depth images' colour bar beside the frames.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from vmts.robots.p1 import P1

    fig = plt.figure(figsize=(12, 6.5))
    grid = fig.add_gridspec(3, len(frames), height_ratios=[1.6, 1, 0.7])
    frame_axes = []  # the frames' axes
    for k, (frame, t) in enumerate(zip(frames, times_s, strict=True)):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(frame)
        ax.set_title(f"t = {t:.1f} s", fontsize=9)
        ax.axis("off")
        frame_axes.append(ax)
    time = np.arange(1, len(actions) + 1) * dt
    ax_a = fig.add_subplot(grid[1, :])
    for j, name in enumerate(P1.joint_names):
        ax_a.plot(time, [a[j] for a in actions], lw=1, label=name)
    ax_a.set_ylabel("action")
    ax_a.legend(fontsize=7, ncol=6, loc="upper right")
    ax_f = fig.add_subplot(grid[2, :], sharex=ax_a)
    for j, side in enumerate(("left", "right")):
        ax_f.plot(time, [f[j] * 100 for f in feet_m], lw=1, label=f"{side} foot")
    ax_f.set_ylabel("clearance (cm)")
    ax_f.set_xlabel("time (s)")
    ax_f.legend(fontsize=7, loc="upper right")
    for ax in (ax_a, ax_f):
        ax.grid(alpha=0.3)
        for t in times_s:
            ax.axvline(t, color="k", lw=0.8, ls=":")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.95 if depth_range is not None else 1, 1))
    if depth_range is not None:  # beside the last frame, as tall as its image
        cax = frame_axes[-1].inset_axes((1.03, 0.0, 0.04, 1.0))
        bar = fig.colorbar(ScalarMappable(Normalize(*depth_range), DEPTH_CMAP), cax=cax)
        bar.set_label("depth (m)", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    fig.canvas.draw()
    image = np.asarray(cast("FigureCanvasAgg", fig.canvas).buffer_rgba())[..., :3].copy()  # the Agg backend
    plt.close(fig)
    return image


def check_depth_cfg(cfg: DepthVideoCfg, env_cfg: EnvCfg) -> Path:
    """Refuse bad settings before any work; returns the video path.

    Raises:
        ConfigError: naming the option, its value and what was expected.
    """
    if cfg.terrain_type not in TERRAIN_TYPES:
        raise ConfigError(f"unknown terrain type {cfg.terrain_type!r}; expected one of {list(TERRAIN_TYPES)}")
    camera = env_cfg.depth_camera
    frame_s = camera.update_period_steps * env_cfg.sim_dt_s * env_cfg.decimation
    if cfg.duration_s < frame_s:
        raise ConfigError(f"--duration-s must hold at least one depth frame ({frame_s:g} s), got {cfg.duration_s}")
    # the scene is rendered 4:3 beside the depth image, which is scaled up to --height
    check_recording(cfg.duration_s, cfg.command, [("--height", cfg.height, camera.height, OFFSCREEN_MAX[1])])
    out = check_output(cfg.output, VIDEO_SUFFIXES, "--output")
    check_output(out.with_name(out.stem + "_strip.png"), (".png",), "--output's side file")
    return out


def record_depth(cfg: DepthVideoCfg) -> list[Path]:
    """Run the rollout and write the video and PNG strip; returns the written paths."""
    train_cfg, data, env_cfg = single_robot_setup(cfg.checkpoint, cfg.duration_s, cfg.seed)
    out = check_depth_cfg(cfg, env_cfg)
    env_cfg.terrain.kind = "curriculum"
    env_cfg.terrain.curriculum = False
    env_cfg.terrain.proportions = {cfg.terrain_type: 1.0}
    if not 0 <= cfg.level < env_cfg.terrain.num_levels:
        raise ConfigError(f"level {cfg.level} must be in [0, {env_cfg.terrain.num_levels})")
    env_cfg.depth_camera.enabled = True
    env = LocomotionEnv(env_cfg, device="cpu")
    env.place_on_level(cfg.level)
    policy = make_policy(data, train_cfg, env)
    env.commands[:] = torch.tensor(cfg.command)

    cam = env.camera
    if cam is None:  # turned on above; an env without one is a bug
        raise RuntimeError("vmts depth: the env has no depth camera")
    width = int(cfg.height * 4 / 3)
    renderer = make_renderer(env.sim.model_of(0), width, cfg.height)
    scenes, depths, frame_steps, actions, feet = [], [], [], [], []
    obs = env.get_observations()
    for step in range(int(round(cfg.duration_s / env.dt))):
        action = policy(obs)
        obs, _, dones, _ = env.step(action)
        policy.reset(dones)
        env.commands[:] = torch.tensor(cfg.command)
        actions.append(action[0].tolist())
        feet.append(env.feet.clearance_m[0].tolist())
        if step % cam.cfg.update_period_steps:
            continue
        frame_steps.append(step)
        depths.append(cam.latest[0].numpy().copy())
        if renderer is not None:
            scenes.append(_render(renderer, env))
    env.close()
    near_m, far_m = depth_range_m(depths, cam.cfg.far_m)
    frames = []
    for k, d in enumerate(depths):
        depth = colorize_depth(d, near_m, far_m, cfg.height)
        if renderer is not None:
            pad = np.zeros((cfg.height, depth.shape[1], 3), np.uint8)
            pad[: depth.shape[0]] = depth
            depth = np.concatenate([scenes[k], pad], axis=1)
        frames.append(depth)
    picks = list(range(0, len(frames), max(1, len(frames) // 4)))[:4]
    strip_path = out.with_name(out.stem + "_strip.png")
    title = f"{train_cfg.method if train_cfg else 'zero action'} on {cfg.terrain_type}, level {cfg.level}"
    strip = action_strip(
        [frames[i] for i in picks],
        [frame_steps[i] * env.dt for i in picks],
        env.dt,
        actions,
        feet,
        title,
        depth_range=(near_m, far_m),
    )
    written = [write_video(out, frames, 10), write_image(strip_path, strip)]
    for p in written:
        print(f"wrote {p}")
    return written

"""``vmts depth``: a rollout on terrain, writing the depth images beside the rendered scene.

Like the paper's simulation figure: the left half of each frame is the scene (offscreen MuJoCo),
the right half the student's depth image (z-depth, colour-mapped, near = bright). Without an
offscreen renderer only the depth images are written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from vmts.envs.config import EnvCfg
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.play import _make_renderer, _render, check_recording, write_image, write_video
from vmts.evaluation.policy import make_policy, single_robot_setup
from vmts.outputs import VIDEO_SUFFIXES, check_output
from vmts.sim.scene import OFFSCREEN_MAX
from vmts.terrain import TERRAIN_TYPES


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
    output: str = "results/depth.mp4"
    """Video path; ``_strip.png`` is written beside it."""
    height: int = 240
    """Frame height in pixels (the depth image is scaled to it)."""
    seed: int = 0


def _colorize(depth_m: np.ndarray, far_m: float, height: int) -> np.ndarray:
    import matplotlib

    img = matplotlib.colormaps["magma"](1.0 - np.clip(depth_m / far_m, 0, 1))[..., :3]
    scale = max(1, height // depth_m.shape[0])
    img = np.kron(img, np.ones((scale, scale, 1)))
    return (img * 255).astype(np.uint8)


def check_depth_cfg(cfg: DepthVideoCfg, env_cfg: EnvCfg) -> Path:
    """Refuse bad settings before any work; returns the video path.

    Raises:
        ValueError: naming the option, its value and what was expected.
    """
    if cfg.terrain_type not in TERRAIN_TYPES:
        raise ValueError(f"unknown terrain type {cfg.terrain_type!r}; expected one of {list(TERRAIN_TYPES)}")
    camera = env_cfg.depth_camera
    frame_s = camera.update_period_steps * env_cfg.sim_dt_s * env_cfg.decimation
    if cfg.duration_s < frame_s:
        raise ValueError(f"--duration-s must hold at least one depth frame ({frame_s:g} s), got {cfg.duration_s}")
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
        raise ValueError(f"level {cfg.level} must be in [0, {env_cfg.terrain.num_levels})")
    env_cfg.depth_camera.enabled = True
    env = LocomotionEnv(env_cfg, device="cpu")
    env.place_on_level(cfg.level)
    policy = make_policy(data, train_cfg, env)
    env.commands[:] = torch.tensor(cfg.command)

    cam = env.camera
    width = int(cfg.height * 4 / 3)
    renderer = _make_renderer(env.sim.model_of(0), width, cfg.height)
    frames = []
    obs = env.get_observations()
    for step in range(int(round(cfg.duration_s / env.dt))):
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        env.commands[:] = torch.tensor(cfg.command)
        if step % cam.cfg.update_period_steps:
            continue
        depth = _colorize(cam.latest[0].numpy(), cam.cfg.far_m, cfg.height)
        if renderer is not None:
            scene = _render(renderer, env)
            pad = np.zeros((cfg.height, depth.shape[1], 3), np.uint8)
            pad[: depth.shape[0]] = depth
            frames.append(np.concatenate([scene, pad], axis=1))
        else:
            frames.append(depth)
    env.close()
    strip = np.concatenate([f for f in frames[:: max(1, len(frames) // 4)][:4]], axis=0)
    written = [write_video(out, frames, 10), write_image(out.with_name(out.stem + "_strip.png"), strip)]
    for p in written:
        print(f"wrote {p}")
    return written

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

from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.play import _make_renderer, _render
from vmts.evaluation.policy import make_policy, single_robot_setup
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


def record_depth(cfg: DepthVideoCfg) -> list[Path]:
    """Run the rollout and write the video and PNG strip; returns the written paths."""
    if cfg.terrain_type not in TERRAIN_TYPES:
        raise ValueError(f"unknown terrain type {cfg.terrain_type!r}; expected one of {list(TERRAIN_TYPES)}")
    train_cfg, data, env_cfg = single_robot_setup(cfg.checkpoint, cfg.duration_s, cfg.seed)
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

    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    cam = env.camera
    width = int(cfg.height * 4 / 3)
    renderer = _make_renderer(env.sim.models[0], width, cfg.height)
    from mujoco import MjData

    scratch = MjData(env.sim.models[0])
    frames = []
    obs = env.get_observations()
    for step in range(int(round(cfg.duration_s / env.dt))):
        obs, _, dones, _ = env.step(policy(obs))
        env.commands[:] = torch.tensor(cfg.command)
        if step % cam.cfg.update_period_steps:
            continue
        depth = _colorize(cam.latest[0].numpy(), cam.cfg.far_m, cfg.height)
        if renderer is not None:
            scene = _render(renderer, env, scratch)
            pad = np.zeros((cfg.height, depth.shape[1], 3), np.uint8)
            pad[: depth.shape[0]] = depth
            frames.append(np.concatenate([scene, pad], axis=1))
        else:
            frames.append(depth)
    env.close()
    import imageio.v2 as imageio

    imageio.mimsave(out, frames, fps=10, macro_block_size=8)
    strip = np.concatenate([f for f in frames[:: max(1, len(frames) // 4)][:4]], axis=0)
    strip_path = out.with_name(out.stem + "_strip.png")
    imageio.imwrite(strip_path, strip)
    for p in (out, strip_path):
        print(f"wrote {p}")
    return [out, strip_path]

"""``vmts play``: run a policy and record a video (offscreen MuJoCo) plus a PNG strip.

Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (set by ``vmts/__init__.py``
unless the user chose one) or
``osmesa``. Where no renderer can be created, the command falls back to trajectory plots
(base height, velocity against command, foot heights) so a headless CI box still shows a gait.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import make_policy, single_robot_setup


@dataclass
class PlayCfg:
    """``vmts play``: record a policy walking."""

    checkpoint: str = ""
    """Checkpoint to play; empty = the zero-action (standing) robot."""
    duration_s: float = 6.0
    """Length of the recording."""
    command: tuple[float, float, float] = (0.4, 0.0, 0.0)
    """Fixed (v_x, v_y, yaw rate) command of the played robot."""
    output: str = "results/play.mp4"
    """Video path (.mp4 or .gif); a ``_strip.png`` and ``_traj.png`` are written beside it."""
    width: int = 480
    height: int = 360
    fps: int = 25
    """Video frame rate (the policy runs at 50 Hz; every other step is rendered)."""
    seed: int = 3
    """Seed of the spawn state."""


def play(cfg: PlayCfg) -> list[Path]:
    """Run one robot and write video, PNG strip and trajectory plot; returns the written paths."""
    train_cfg, data, env_cfg = single_robot_setup(cfg.checkpoint, cfg.duration_s, cfg.seed)
    env = LocomotionEnv(env_cfg, device="cpu")
    policy = make_policy(data, train_cfg, env)
    env.commands[:] = torch.tensor(cfg.command)

    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    renderer = _make_renderer(env.sim.models[0], cfg.width, cfg.height)
    frames: list[np.ndarray] = []
    traj: dict[str, list] = {k: [] for k in ("t", "height", "vx", "vy", "cmd", "foot_h")}
    render_every = max(1, int(round(1.0 / (cfg.fps * env.dt))))
    obs = env.get_observations()
    data_r = mujoco.MjData(env.sim.models[0])
    for step in range(int(round(cfg.duration_s / env.dt))):
        obs, _, dones, _ = env.step(policy(obs))
        env.commands[:] = torch.tensor(cfg.command)
        traj["t"].append(step * env.dt)
        traj["height"].append(float(env.base_height[0]))
        traj["vx"].append(float(env.base_lin_vel_b[0, 0]))
        traj["vy"].append(float(env.base_lin_vel_b[0, 1]))
        traj["cmd"].append(cfg.command[0])
        foot_z = env.sim.state().foot_pos_w[0, :, 2].numpy() - 0.032
        traj["foot_h"].append(foot_z)
        if renderer is not None and step % render_every == 0:
            frames.append(_render(renderer, env, data_r))
    env.close()
    written = [_plot_trajectory(traj, out.with_name(out.stem + "_traj.png"))]
    if frames:
        import imageio.v2 as imageio

        imageio.mimsave(out, frames, fps=cfg.fps) if out.suffix == ".gif" else imageio.mimsave(
            out, frames, fps=cfg.fps, macro_block_size=8
        )
        strip = np.concatenate(frames[:: max(1, len(frames) // 6)][:6], axis=1)
        strip_path = out.with_name(out.stem + "_strip.png")
        imageio.imwrite(strip_path, strip)
        written += [out, strip_path]
    else:
        print("no offscreen renderer (set MUJOCO_GL=egl or osmesa); wrote trajectory plots only")
    for p in written:
        print(f"wrote {p}")
    return written


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer | None:
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no GL platform: fall back to plots
        print(f"offscreen rendering unavailable ({type(exc).__name__}: {exc})")
        return None


def _render(renderer: mujoco.Renderer, env: LocomotionEnv, data: mujoco.MjData) -> np.ndarray:
    model = env.sim.models[0]
    mujoco.mj_setState(model, data, env.sim._state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = data.qpos[:3] - np.array([0.0, 0.0, 0.25])
    cam.distance, cam.azimuth, cam.elevation = 2.2, 120.0, -15.0
    renderer.update_scene(data, camera=cam)
    return renderer.render().copy()


def _plot_trajectory(traj: dict[str, list], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = np.array(traj["t"])
    ax[0].plot(t, traj["height"])
    ax[0].set_ylabel("base height (m)")
    ax[1].plot(t, traj["vx"], label="v_x")
    ax[1].plot(t, traj["vy"], label="v_y")
    ax[1].plot(t, traj["cmd"], "k--", label="command v_x")
    ax[1].set_ylabel("velocity (m/s)")
    ax[1].legend(loc="upper right")
    foot = np.array(traj["foot_h"])
    ax[2].plot(t, foot[:, 0], label="left")
    ax[2].plot(t, foot[:, 1], label="right")
    ax[2].set_ylabel("foot height (m)")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

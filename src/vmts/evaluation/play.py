"""``vmts play``: run a policy and record a video (offscreen MuJoCo) plus a PNG strip.

Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (set by ``vmts/__init__.py``
unless the user chose one) or
``osmesa``. Where no renderer can be created, the command falls back to trajectory plots
(base height, velocity against command, foot heights) so a headless CI box still shows a gait.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

from vmts.envs.locomotion import LocomotionEnv
from vmts.errors import ConfigError
from vmts.evaluation.policy import make_policy, single_robot_setup
from vmts.evaluation.video import make_renderer, render_following, write_image, write_video
from vmts.outputs import VIDEO_SUFFIXES, atomic_write, check_output
from vmts.sim.scene import OFFSCREEN_MAX

MAX_RECORDING_S = 600.0
"""Longest ``play``/``depth`` recording (every frame is kept in memory)."""


@dataclass
class PlayCfg:
    """``vmts play``: record a policy walking."""

    checkpoint: str = ""
    """Checkpoint to play; empty = the zero-action (standing) robot."""
    duration_s: float = 6.0
    """Length of the recording."""
    command: tuple[float, float, float] = (0.4, 0.0, 0.0)
    """Fixed (v_x, v_y, yaw rate) command of the played robot."""
    output: str = "logs/play.mp4"
    """Video path (.mp4 or .gif); a ``_strip.png`` and ``_traj.png`` are written beside it."""
    width: int = 480
    height: int = 360
    fps: int = 25
    """Video frame rate (the policy runs at 50 Hz; every other step is rendered)."""
    seed: int = 3
    """Seed of the spawn state."""


def check_recording(duration_s: float, command: Sequence[float], sizes: Sequence[tuple[str, int, int, int]]) -> None:
    """Check the numbers of a recording (``play``, ``depth``) before any env is built.

    Args:
        duration_s: Length of the rollout (s), finite and in (0, ``MAX_RECORDING_S``].
        command: The fixed (v_x, v_y, yaw rate) command, finite.
        sizes: (option name, value, lowest, highest) integer settings (pixels, fps).

    Raises:
        ConfigError: naming the option, its value and the accepted range.
    """
    if not (math.isfinite(duration_s) and 0 < duration_s <= MAX_RECORDING_S):
        raise ConfigError(f"--duration-s must be a number of seconds in (0, {MAX_RECORDING_S:g}], got {duration_s}")
    if not all(math.isfinite(c) for c in command):
        raise ConfigError(f"--command must be three finite numbers (v_x m/s, v_y m/s, yaw rate rad/s), got {command}")
    for name, value, low, high in sizes:
        if not low <= value <= high:
            raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value}")


def check_play_cfg(cfg: PlayCfg) -> Path:
    """Refuse bad settings before any work; returns the video path.

    Raises:
        ConfigError: naming the option, its value and what was expected.
    """
    w, h = OFFSCREEN_MAX
    sizes = [("--width", cfg.width, 16, w), ("--height", cfg.height, 16, h), ("--fps", cfg.fps, 1, 50)]
    check_recording(cfg.duration_s, cfg.command, sizes)
    out = check_output(cfg.output, VIDEO_SUFFIXES, "--output")
    for side in ("_traj.png", "_strip.png"):
        check_output(out.with_name(out.stem + side), (".png",), "--output's side file")
    return out


def play(cfg: PlayCfg) -> list[Path]:
    """Run one robot and write video, PNG strip and trajectory plot; returns the written paths."""
    out = check_play_cfg(cfg)
    train_cfg, data, env_cfg = single_robot_setup(cfg.checkpoint, cfg.duration_s, cfg.seed)
    env = LocomotionEnv(env_cfg, device="cpu")
    policy = make_policy(data, train_cfg, env)
    env.commands[:] = torch.tensor(cfg.command)

    renderer = make_renderer(env.sim.model_of(0), cfg.width, cfg.height)
    frames: list[np.ndarray] = []
    traj: dict[str, list] = {k: [] for k in ("t", "height", "vx", "vy", "cmd", "foot_h")}
    render_every = max(1, int(round(1.0 / (cfg.fps * env.dt))))
    obs = env.get_observations()
    for step in range(int(round(cfg.duration_s / env.dt))):
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        env.commands[:] = torch.tensor(cfg.command)
        traj["t"].append(step * env.dt)
        traj["height"].append(float(env.base_height[0]))
        traj["vx"].append(float(env.base_lin_vel_b[0, 0]))
        traj["vy"].append(float(env.base_lin_vel_b[0, 1]))
        traj["cmd"].append(cfg.command[0])
        foot_z = env.sim.state().foot_pos_w[0, :, 2].numpy() - 0.032
        traj["foot_h"].append(foot_z)
        if renderer is not None and step % render_every == 0:
            frames.append(_render(renderer, env))
    env.close()
    written = [atomic_write(out.with_name(out.stem + "_traj.png"), lambda p: _plot_trajectory(traj, p))]
    if frames:
        strip = np.concatenate(frames[:: max(1, len(frames) // 6)][:6], axis=1)
        written += [write_video(out, frames, cfg.fps), write_image(out.with_name(out.stem + "_strip.png"), strip)]
    else:
        print("no offscreen renderer (set MUJOCO_GL=egl or osmesa); wrote trajectory plots only")
    for p in written:
        print(f"wrote {p}")
    return written


def _render(renderer: mujoco.Renderer, env: LocomotionEnv) -> np.ndarray:
    return render_following(renderer, env.sim.data_of(0))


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

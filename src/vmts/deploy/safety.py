"""The deploy layer's safety: target clipping, the checks that send the robot to damping, and their limits.

Every function is pure (numbers in, numbers or a reason out), so the controller's state machine
(:mod:`vmts.deploy.controller`) and its tests read the same rules:

- :func:`clip_targets`: joint targets inside the joint limits and such that the PD torque
  kp (q* - q) - kd dq stays inside the effort limit at the current q and dq (what LimX's own
  controller does per joint before it sends a command);
- :func:`check_inputs`: the reason to stop, or None: a non-finite state, IMU or command; a state
  or depth frame older than its bound (the watchdog); the base tilted past its bound or lower than
  its bound over the feet (the e-stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vmts.errors import ConfigError


@dataclass
class SafetyCfg:
    """Bounds of the deploy layer (``vmts deploy --safety.*``)."""

    max_state_age_s: float = 0.04
    """Joint state or IMU older than this -> damping (LimX's SDK drops packets: gaps of 10-20 ms happen)."""
    max_depth_age_s: float = 0.5
    """Depth frame older than this (a vision policy) -> damping (the policy refreshes at 10 Hz)."""
    max_tilt_rad: float = 0.8
    """Base tilt from upright beyond this -> damping (the training ended episodes at 1.0 rad)."""
    min_base_height_m: float = 0.3
    """Base height over the lowest foot below this -> damping (the training ended episodes at 0.25 m)."""
    damping_kd: float = 1.0
    """Kd (N m s/rad) of the damping mode, with Kp 0 (LimX's safe stop)."""
    stand_s: float = 1.0
    """Time to interpolate from the measured pose to the default pose before walking."""
    stand_kp: float = 42.0
    stand_kd: float = 3.5
    """Gains of the stand phase (LimX's controller's for the P1)."""

    def check(self) -> SafetyCfg:
        """Raise ``ValueError`` naming a bound out of range."""
        for name in ("max_state_age_s", "max_depth_age_s", "max_tilt_rad", "stand_s", "stand_kp"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"safety.{name} must be a number > 0, got {v!r}")
        for name in ("damping_kd", "stand_kd"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"safety.{name} must be a number >= 0, got {v!r}")
        if not 0 <= self.min_base_height_m < 1.0:
            raise ConfigError(f"safety.min_base_height_m must be in [0, 1) m, got {self.min_base_height_m!r}")
        if self.max_tilt_rad > math.pi / 2:
            raise ConfigError(f"safety.max_tilt_rad must be <= pi/2 (a fallen robot), got {self.max_tilt_rad!r}")
        return self


def clip_targets(
    target: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    kp: float,
    kd: float,
    effort: float,
    limits: np.ndarray,
) -> np.ndarray:
    """[J] targets inside the joint limits and the torque limit at the current state.

    Args:
        target: [J] desired joint positions (rad).
        q, dq: [J] measured joint positions (rad) and velocities (rad/s).
        kp, kd: PD gains; effort: torque limit (N m).
        limits: [J, 2] joint limits (rad).

    Returns:
        The targets clipped first to the limits, then to [q + (kd dq - effort) / kp, q + (kd dq + effort) / kp],
        so that |kp (q* - q) - kd dq| <= effort.
    """
    out = np.clip(target, limits[:, 0], limits[:, 1])
    lo = q + (kd * dq - effort) / kp
    hi = q + (kd * dq + effort) / kp
    return np.clip(out, lo, hi)


def tilt_rad(quat_wxyz: np.ndarray) -> float:
    """Angle (rad) between the base's z axis and the world's (0 upright)."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    n = w * w + x * x + y * y + z * z
    up_z = 1 - 2 * (x * x + y * y) / n if n > 0 else -1.0
    return math.acos(max(-1.0, min(1.0, up_z)))


def check_inputs(
    cfg: SafetyCfg,
    values: dict[str, np.ndarray],
    ages_s: dict[str, float],
    quat_wxyz: np.ndarray,
    base_height_m: float | None,
) -> str | None:
    """The reason to go to damping now, or None.

    Args:
        values: named inputs that must be finite (joint q, dq, IMU quaternion and gyro, command, depth).
        ages_s: age (s) of each input that has a bound: ``state`` and ``imu`` (``max_state_age_s``),
            ``depth`` (``max_depth_age_s``).
        quat_wxyz: base orientation.
        base_height_m: base height over the lowest foot (leg kinematics), or None where unknown.
    """
    for name, v in values.items():
        a = np.asarray(v, dtype=np.float64)
        if a.size == 0 or not np.isfinite(a).all():
            return f"non-finite {name}"
    for name, age in ages_s.items():
        bound = cfg.max_depth_age_s if name == "depth" else cfg.max_state_age_s
        if not age <= bound:
            return f"stale {name} ({age * 1000:.0f} ms > {bound * 1000:.0f} ms)"
    t = tilt_rad(quat_wxyz)
    if t > cfg.max_tilt_rad:
        return f"tilt {t:.2f} rad > {cfg.max_tilt_rad:.2f}"
    if base_height_m is not None and base_height_m < cfg.min_base_height_m:
        return f"base height {base_height_m:.2f} m < {cfg.min_base_height_m:.2f}"
    return None

"""Depth frames for a deployed policy: a sensor's frame onto the policy's pinhole, and its pipeline.

A policy trained on 64 x 40 z-depth images at 87 deg of horizontal FOV reads, on a robot, frames of
another sensor (a D435i streams 848 x 480 at about 87 x 58 deg). :func:`resample_depth` reprojects
a sensor frame onto the policy's pinhole: both share the optical centre and axis, so z-depth is
the same along a ray and each policy pixel takes the sensor pixel its ray falls on (nearest). Where
the policy's view is larger than the sensor's (the 64 x 40 image spans 61 deg vertically, the D435i
58), the rows outside read as no return. :class:`DepthInput` then applies what training applied to
every frame: invalid pixels (0, NaN, beyond far) read as far, clip, normalize, and the refresh and
latency timing of ``policy.json``.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from vmts.deploy.metadata import DepthSpec, Intrinsics
from vmts.errors import ConfigError


def resample_depth(frame_m: np.ndarray, sensor: Intrinsics, policy: Intrinsics) -> np.ndarray:
    """[H, W] z-depth (m) on the policy's pinhole from a [h, w] sensor frame of the same optical centre.

    Pixels of the sensor that have no return (0 or not finite) stay 0; policy pixels outside the
    sensor's view are 0 (no return). The output is in metres with 0 = invalid, as the sensor's.

    Raises:
        ConfigError: the frame's shape is not the sensor's.
    """
    if frame_m.shape != (sensor.height, sensor.width):
        raise ConfigError(
            f"depth frame of shape {frame_m.shape}, expected the sensor's {(sensor.height, sensor.width)}"
        )
    k = policy
    v, u = np.meshgrid(np.arange(k.height), np.arange(k.width), indexing="ij")
    # the policy pixel's ray (x_n, y_n) = ((u - cx) / fx, (v - cy) / fy) lands on the sensor pixel
    su = np.rint((u - k.cx) / k.fx * sensor.fx + sensor.cx).astype(int)
    sv = np.rint((v - k.cy) / k.fy * sensor.fy + sensor.cy).astype(int)
    inside = (su >= 0) & (su < sensor.width) & (sv >= 0) & (sv < sensor.height)
    out = np.zeros((k.height, k.width), dtype=np.float32)
    out[inside] = frame_m[sv[inside], su[inside]]
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)


def normalized_image(depth_m: np.ndarray, spec: DepthSpec) -> np.ndarray:
    """[H, W] z-depth (m, 0 or non-finite = no return) -> [H, W] the policy's input in [-0.5, 0.5].

    No return reads as ``far_m`` (training's ray misses); then clip to [near, far] and map to [-0.5, 0.5].
    """
    d = np.asarray(depth_m, dtype=np.float32)
    d = np.where(np.isfinite(d) & (d > 0.0), d, spec.far_m)
    d = np.clip(d, spec.near_m, spec.far_m)
    return ((d - spec.near_m) / (spec.far_m - spec.near_m) - 0.5).astype(np.float32)


class DepthInput:
    """The policy's [1, F, H, W] depth input from frames captured at the policy's steps, as in training.

    At step 0 the first frame fills every input frame. Then at each step k with
    k % update_period_steps == 0 a new frame is captured and the input gains (newest last) the
    frame captured a period earlier (latency 1) or that frame (latency 0); between those steps the
    input is held. :meth:`due` says whether step k consumes a frame.
    """

    def __init__(self, spec: DepthSpec) -> None:
        self.spec = spec
        self.latest: np.ndarray | None = None
        self.image = np.zeros((1, spec.frames, spec.intrinsics.height, spec.intrinsics.width), dtype=np.float32)

    def due(self, k: int) -> bool:
        """Whether policy step ``k`` (0 first) consumes a new frame."""
        return k == 0 or k % self.spec.update_period_steps == 0

    def update(self, k: int, frame_m: np.ndarray | None) -> np.ndarray:
        """The [1, F, H, W] input at step ``k`` given the frame captured now ([H, W] m; needed when due).

        Raises:
            ValueError: a due step without a frame, or a frame of another size.
        """
        s = self.spec
        if not self.due(k):
            return self.image
        if frame_m is None:
            raise ConfigError(f"policy step {k} needs a depth frame (every {s.update_period_steps} steps), got none")
        shape = (s.intrinsics.height, s.intrinsics.width)
        if frame_m.shape != shape:
            raise ConfigError(f"depth frame of shape {frame_m.shape}, expected {shape} (policy.json)")
        frame_m = np.array(frame_m, dtype=np.float32)  # a copy: drivers reuse their frame buffers
        if k == 0:
            self.latest = frame_m
            self.image[:] = normalized_image(frame_m, s)[None, None]
            return self.image
        shown = cast(np.ndarray, self.latest) if s.latency_frames == 1 else frame_m  # set by the first frame
        self.latest = frame_m
        self.image = np.concatenate([self.image[:, 1:], normalized_image(shown, s)[None, None]], axis=1)
        return self.image

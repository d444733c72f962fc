"""A D435i through ``pyrealsense2``: z-depth frames in metres (0 = no return) and their arrival times.

The stream is the D435i's depth at 848 x 480, 30 fps (its best depth resolution; the policy's pinhole
is reached by :func:`vmts.deploy.depth.resample_depth` from the intrinsics the camera reports).
Post-processing as legged-robot deployments use it: a threshold filter (beyond 1.5 x the policy's
far clip reads as no return), the spatial edge-preserving filter and the temporal filter; holes are
not filled, since training saw no return as far, not as a guess. Frames are taken by a thread; the
watchdog reads each frame's age on this process's monotonic clock.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from vmts.deploy.depth import Intrinsics
from vmts.deploy.metadata import DepthSpec
from vmts.errors import ConfigError

WIDTH, HEIGHT, FPS = 848, 480, 30


class RealSenseDepth:
    """The latest D435i depth frame (m) and its arrival time.

    Raises:
        ConfigError: pyrealsense2 cannot be imported, or no RealSense camera is connected (one line).
    """

    def __init__(self, spec: DepthSpec) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as exc:
            raise ConfigError(
                f"pyrealsense2 cannot be imported ({exc}); pip install -e '.[deploy]' (it needs libusb-1.0)"
            ) from exc
        if len(rs.context().query_devices()) == 0:
            raise ConfigError("no RealSense camera is connected (the student needs its D435i: check the USB 3 cable)")
        self.rs = rs
        self.pipeline = rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.depth, WIDTH, HEIGHT, rs.format.z16, FPS)
        profile = self.pipeline.start(config)
        self.scale = profile.get_device().first_depth_sensor().get_depth_scale()
        k = profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics()
        self.intrinsics = Intrinsics(k.width, k.height, k.fx, k.fy, k.ppx, k.ppy)
        spatial, temporal = rs.spatial_filter(), rs.temporal_filter()
        for f in (spatial, temporal):  # no hole filling (the temporal filter's persistence fills by default)
            f.set_option(rs.option.holes_fill, 0)
        self.filters = [rs.threshold_filter(0.0, 1.5 * spec.far_m), spatial, temporal]
        self.lock = threading.Lock()
        self.frame: tuple[np.ndarray, float] | None = None
        self.running = True
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self) -> None:
        while self.running:
            frames = self.pipeline.wait_for_frames()
            depth = frames.get_depth_frame()
            if not depth:
                continue
            for f in self.filters:
                depth = f.process(depth)
            z = np.asanyarray(depth.get_data()).astype(np.float32) * self.scale
            with self.lock:
                self.frame = (z, time.monotonic())

    def latest(self) -> tuple[np.ndarray, float] | None:
        """The latest frame (m, 0 = no return) and its arrival time, or None before the first."""
        with self.lock:
            return self.frame

    def close(self) -> None:
        """Stop the stream."""
        self.running = False
        self.pipeline.stop()

"""A depth camera over shared memory between two processes on one machine (``vmts sim-robot`` -> ``vmts deploy``).

The writer owns a named shared-memory block: a header of float64 (sequence number, capture time on
the shared monotonic clock, width, height, fx, fy, cx, cy) and the latest [H, W] float32 frame in
metres (0 = no return, as a D435i). The sequence number is odd while a frame is being written
(a seqlock): the reader retries until it reads an even number that did not change across its copy,
so it never sees half of one frame and half of another.
"""

from __future__ import annotations

import contextlib
import time
from multiprocessing import resource_tracker, shared_memory
from typing import cast

import numpy as np

from vmts.deploy.depth import Intrinsics
from vmts.errors import ConfigError

HEADER = 8
"""float64 fields before the frame: seq, time, width, height, fx, fy, cx, cy."""


def block_name(domain: str) -> str:
    """The shared-memory name of a depth link (one per SDK domain, so parallel pairs stay apart)."""
    return f"vmts_depth_{domain}"


class DepthWriter:
    """The camera side: creates the block and publishes frames."""

    def __init__(self, name: str, intrinsics: Intrinsics) -> None:
        self.k = intrinsics
        size = HEADER * 8 + intrinsics.width * intrinsics.height * 4
        try:
            self.shm = shared_memory.SharedMemory(name=name, create=True, size=size)
        except FileExistsError:  # a previous run's block: take it over
            old = shared_memory.SharedMemory(name=name)
            old.close()
            old.unlink()
            self.shm = shared_memory.SharedMemory(name=name, create=True, size=size)
        self.header = np.ndarray((HEADER,), dtype=np.float64, buffer=self.shm.buf)
        shape = (intrinsics.height, intrinsics.width)
        self.frame = np.ndarray(shape, dtype=np.float32, buffer=cast(memoryview, self.shm.buf)[HEADER * 8 :])
        k = intrinsics
        self.header[:] = [0, 0, k.width, k.height, k.fx, k.fy, k.cx, k.cy]

    def publish(self, frame_m: np.ndarray, t: float | None = None) -> None:
        """Write one [H, W] frame (m) captured at monotonic time ``t`` (default now)."""
        seq = self.header[0]
        self.header[0] = seq + 1  # odd: writing
        self.frame[:] = frame_m
        self.header[1] = time.monotonic() if t is None else t
        self.header[0] = seq + 2

    def close(self) -> None:
        """Release and remove the block."""
        del self.header, self.frame
        self.shm.close()
        self.shm.unlink()


class DepthReader:
    """The policy side: reads the latest frame and its capture time.

    Raises:
        ConfigError: no camera publishes under ``name`` (the camera process is not running).
    """

    def __init__(self, name: str) -> None:
        try:
            self.shm = shared_memory.SharedMemory(name=name)
        except FileNotFoundError as exc:
            raise ConfigError(f"no depth camera at shared memory {name!r}: start the camera side first") from exc
        with contextlib.suppress(Exception):  # the reader does not own the block: the tracker must not remove it
            resource_tracker.unregister(self.shm._name, "shared_memory")  # ty: ignore[missing-attribute]
        self.header = np.ndarray((HEADER,), dtype=np.float64, buffer=self.shm.buf)
        _, _, w, h, fx, fy, cx, cy = self.header.tolist()
        self.intrinsics = Intrinsics(int(w), int(h), fx, fy, cx, cy)
        self.frame = np.ndarray((int(h), int(w)), dtype=np.float32, buffer=cast(memoryview, self.shm.buf)[HEADER * 8 :])

    def latest(self) -> tuple[np.ndarray, float] | None:
        """A copy of the latest frame (m) and its capture time, or None before the first frame."""
        for _ in range(100):
            seq = self.header[0]
            if seq % 2 == 1:
                continue
            frame, t = self.frame.copy(), float(self.header[1])
            if self.header[0] == seq:
                return None if seq == 0 else (frame, t)
        return None

    def close(self) -> None:
        """Detach (the writer removes the block)."""
        del self.header, self.frame
        self.shm.close()

"""The depth camera's reference: MuJoCo's own ray cast (``mujoco.mj_ray``) through each pixel of a pinhole."""

import mujoco
import numpy as np

TERRAIN = np.array([1, 0, 0, 0, 0, 0], np.uint8)
"""Geom groups a ray may hit: the terrain (group 0) only."""
TERRAIN_AND_LEGS = np.array([1, 0, 1, 0, 0, 0], np.uint8)
"""The terrain and the robot's legs (group 2)."""


def mj_ray_depth(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pos: np.ndarray,
    rot: np.ndarray,
    focal_px: float,
    size: tuple[int, int],
    far_m: float,
    max_range_m: float,
    groups: np.ndarray = TERRAIN,
    pixels: range | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Z-depth (m) and hit geom of each pixel (row-major index) of a camera at ``pos``, ``rot``.

    The camera looks along its x axis with y left and z up; pixel (u, v) of a ``size`` = (width,
    height) image has the ray (1, -(u - (W-1)/2) / f, -(v - (H-1)/2) / f). A ray that hits nothing
    within ``max_range_m`` reads ``far_m`` (geom -1).
    """
    w, h = size
    pixels = range(w * h) if pixels is None else pixels
    depth, hit = np.empty(len(pixels)), np.empty(len(pixels), dtype=int)
    geom = np.zeros(1, np.int32)
    for i, p in enumerate(pixels):
        dc = np.array([1.0, -(p % w - 0.5 * (w - 1)) / focal_px, -(p // w - 0.5 * (h - 1)) / focal_px])
        dc /= np.linalg.norm(dc)
        t = mujoco.mj_ray(model, data, pos, rot @ dc, groups, 1, -1, geom)
        miss = t < 0 or t > max_range_m
        depth[i], hit[i] = (far_m, -1) if miss else (t * dc[0], int(geom[0]))
    return depth, hit

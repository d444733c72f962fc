"""Batched pinhole ray casting against the tile meshes with NVIDIA Warp (one kernel, CPU or CUDA).

Each env casts its camera's rays into the BVH of its own tile's mesh (``vmts.terrain.mesh``). On
the CPU device Warp runs a kernel on one thread, so the env batch is split into chunks launched
from a small thread pool; Warp's CPU launches release the GIL, so the chunks run on all cores.
"""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
import warp as wp

from vmts.warp_runtime import init_warp


@wp.func
def ray_capsule(o: wp.vec3, d: wp.vec3, c: wp.vec3, a: wp.vec3, half: float, r: float) -> float:
    """Distance along the unit ray o + t d to a capsule (centre c, unit axis a, half-length, radius); -1 if none."""
    p = c - a * half
    ba = a * (2.0 * half)
    oa = o - p
    baba = wp.dot(ba, ba)
    bard = wp.dot(ba, d)
    baoa = wp.dot(ba, oa)
    k2 = baba - bard * bard
    k1 = baba * wp.dot(oa, d) - baoa * bard
    k0 = baba * wp.dot(oa, oa) - baoa * baoa - r * r * baba
    disc = k1 * k1 - k2 * k0
    if disc < 0.0:
        return -1.0
    if k2 > 1.0e-12:
        t = (-k1 - wp.sqrt(disc)) / k2
        y = baoa + t * bard
        if y > 0.0 and y < baba:  # the cylindrical part
            return t
        if y > 0.0:
            oa = o - (p + ba)  # the far cap's sphere
    b = wp.dot(oa, d)
    disc2 = b * b - (wp.dot(oa, oa) - r * r)
    if disc2 < 0.0:
        return -1.0
    return -b - wp.sqrt(disc2)


@wp.kernel
def _depth_kernel(
    mesh_ids: wp.array(dtype=wp.uint64),
    env_mesh: wp.array(dtype=wp.int32),
    cam_pos: wp.array(dtype=wp.vec3),
    cam_rot: wp.array(dtype=wp.mat33),
    focal_px: wp.array(dtype=wp.float32),
    width: int,
    height: int,
    max_range: float,
    leg_pos: wp.array2d(dtype=wp.vec3),
    leg_axis: wp.array2d(dtype=wp.vec3),
    leg_half: wp.array(dtype=wp.float32),
    leg_radius: wp.array(dtype=wp.float32),
    num_legs: int,
    plane_z: wp.array(dtype=wp.float32),
    use_plane: int,
    env_offset: int,
    depth: wp.array2d(dtype=wp.float32),
):
    k, p = wp.tid()
    e = k + env_offset
    u = float(p % width) - 0.5 * float(width - 1)
    v = float(p / width) - 0.5 * float(height - 1)
    f = focal_px[e]
    d_cam = wp.normalize(wp.vec3(1.0, -u / f, -v / f))  # camera frame: x optical axis, y left, z up
    d = cam_rot[e] * d_cam
    best = max_range
    if use_plane != 0:  # the ground replaced by the horizontal plane z = plane_z[e]
        if d[2] < 0.0:
            t_plane = (plane_z[e] - cam_pos[e][2]) / d[2]
            if t_plane > 0.0 and t_plane < best:
                best = t_plane
    else:
        q = wp.mesh_query_ray(mesh_ids[env_mesh[e]], cam_pos[e], d, max_range)
        if q.result:
            best = q.t
    for k in range(num_legs):
        t = ray_capsule(cam_pos[e], d, leg_pos[e, k], leg_axis[e, k], leg_half[k], leg_radius[k])
        if t > 0.0 and t < best:
            best = t
    if best < max_range:
        depth[e, p] = best * d_cam[0]  # z-depth: distance along the optical axis
    else:
        depth[e, p] = -1.0


def resolve_device(device: str | torch.device) -> str:
    """The Warp device for a torch device; warns and falls back to the CPU if CUDA is absent."""
    device = str(device)
    if device.startswith("cuda") and not wp.is_cuda_available():
        warnings.warn(
            f"depth camera: device {device!r} asked for but no CUDA device exists; using the CPU",
            stacklevel=2,
        )
        return "cpu"
    return device


class MeshRaycaster:
    """Depth images of N pinhole cameras, each looking at one of a set of meshes.

    Args:
        meshes: (vertices [V, 3] float32, faces [F, 3] int32) per mesh.
        device: "cpu" or "cuda[:i]".
        num_threads: CPU launches in parallel (default: all cores).
    """

    def __init__(
        self, meshes: list[tuple[np.ndarray, np.ndarray]], device: str = "cpu", num_threads: int | None = None
    ) -> None:
        init_warp()
        self.device = resolve_device(device)
        self._meshes = [
            wp.Mesh(
                points=wp.array(v, dtype=wp.vec3, device=self.device),
                indices=wp.array(f.reshape(-1), dtype=wp.int32, device=self.device),
            )
            for v, f in meshes
        ]
        self.mesh_ids = wp.array([m.id for m in self._meshes], dtype=wp.uint64, device=self.device)
        self.num_threads = num_threads or os.cpu_count() or 1
        self._pool = ThreadPoolExecutor(self.num_threads) if self.device == "cpu" and self.num_threads > 1 else None

    def render(
        self,
        env_mesh: torch.Tensor,
        cam_pos_w: torch.Tensor,
        cam_rot_w: torch.Tensor,
        focal_px: torch.Tensor,
        width: int,
        height: int,
        max_range_m: float,
        legs: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
        plane_z: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """[N, H, W] z-depth (m) per pixel, -1 where no surface lies within ``max_range_m`` along the ray.

        Args:
            env_mesh: [N] int, mesh index of each camera.
            cam_pos_w: [N, 3] camera positions.
            cam_rot_w: [N, 3, 3] camera-to-world rotations (columns: optical axis, left, up).
            focal_px: [N] focal length in pixels.
            legs: optional capsules seen besides the mesh: centres [N, C, 3], unit axes [N, C, 3],
                half-lengths [C] and radii [C] (m).
            plane_z: [N] heights (m): each camera sees the horizontal plane at its height instead of
                its mesh (flat ground under the same camera, the legs still in view).
        """
        n = cam_pos_w.shape[0]
        dev = self.device
        tdev = torch.device(dev)
        args = [
            self.mesh_ids,
            wp.from_torch(env_mesh.to(tdev, torch.int32).contiguous(), dtype=wp.int32),
            wp.from_torch(cam_pos_w.to(tdev, torch.float32).contiguous(), dtype=wp.vec3),
            wp.from_torch(cam_rot_w.to(tdev, torch.float32).contiguous(), dtype=wp.mat33),
            wp.from_torch(focal_px.to(tdev, torch.float32).contiguous(), dtype=wp.float32),
            width,
            height,
            float(max_range_m),
            *self._leg_args(legs, n, tdev),
            wp.from_torch(
                (torch.zeros(n, device=tdev) if plane_z is None else plane_z.to(tdev, torch.float32)).contiguous(),
                dtype=wp.float32,
            ),
            0 if plane_z is None else 1,
        ]
        out = torch.empty(n, height * width, dtype=torch.float32, device=tdev)
        out_wp = wp.from_torch(out)
        if self._pool is None or n < 2 * self.num_threads:
            wp.launch(_depth_kernel, dim=(n, height * width), inputs=[*args, 0, out_wp], device=dev)
        else:
            bounds = np.linspace(0, n, self.num_threads + 1).astype(int)
            jobs = [
                self._pool.submit(
                    wp.launch,
                    _depth_kernel,
                    dim=(int(b - a), height * width),
                    inputs=[*args, int(a), out_wp],
                    device=dev,
                )
                for a, b in zip(bounds[:-1], bounds[1:], strict=True)
                if b > a
            ]
            for j in jobs:
                j.result()
        if dev != "cpu":
            wp.synchronize_device(dev)
        return out.view(n, height, width)

    def _leg_args(self, legs: tuple | None, n: int, tdev: torch.device) -> list:
        if legs is None:
            pos = torch.zeros(n, 1, 3, device=tdev)
            half = torch.zeros(1, device=tdev)
            legs, count = (pos, pos, half, half), 0
        else:
            count = legs[0].shape[1]
        pos, axis, half, radius = (x.to(tdev, torch.float32).contiguous() for x in legs)
        return [
            wp.from_torch(pos, dtype=wp.vec3),
            wp.from_torch(axis, dtype=wp.vec3),
            wp.from_torch(half, dtype=wp.float32),
            wp.from_torch(radius, dtype=wp.float32),
            count,
        ]

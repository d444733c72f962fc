"""Does the student's camera see a step early enough? The ground and a 15 cm step in its image, from geometry.

Run:  python analysis/camera_view.py [--step-m 0.15] [--speed-m-s 0.5] [--out F.json]

The P1's D435i mount (``P1.camera_pos_m``, pitched ``P1.camera_pitch_rad`` down) on a base standing at
``InitStateCfg.base_height_m`` over flat ground, the image's centre column cast onto the ground and onto
a step of ``--step-m`` whose edge lies ``x`` ahead of the base: for the training camera
(``DepthCameraCfg``: 64 x 40, 87 deg across) and for a D435i's full depth stream (848 x 480,
87 x 58 deg), the ground seen (nearest and farthest, m ahead of the base), the farthest z-depth against
the camera's clip, how far ahead the step first shows and how many image rows its riser and top fill
then and at 0.5 m, and the warning that distance gives at ``--speed-m-s``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from vmts.envs.config import InitStateCfg
from vmts.measurements import default_out, write_results
from vmts.robots.p1 import P1
from vmts.sensors.depth_camera import DepthCameraCfg, focal_from_hfov


def row_rays(height_px: int, focal_px: float, pitch_rad: float) -> np.ndarray:
    """[H, 2] (forward, up) directions of the centre column's rays, top row first, in the base's x-z plane."""
    cy = (height_px - 1) / 2
    dz = -(np.arange(height_px) - cy) / focal_px  # camera frame: x optical, z up
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return np.stack([c + s * dz, -s + c * dz], axis=1)


def first_hits(origin: np.ndarray, rays: np.ndarray, step_x_m: float, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """What each ray hits first: 0 ground before the step, 1 riser, 2 step top, -1 nothing; and its z-depth (m).

    ``origin``: (x, z) of the camera over the ground (m); the step's riser stands at x = ``step_x_m``.
    """
    what, depth = np.full(len(rays), -1), np.zeros(len(rays))
    for i, (dx, dz) in enumerate(rays):
        t_riser = (step_x_m - origin[0]) / dx if dx > 0 else math.inf
        z_riser = origin[1] + t_riser * dz
        if 0.0 <= z_riser <= step_m:
            what[i], t = 1, t_riser
        elif dz < 0 and z_riser > step_m:  # over the edge: the top, if it comes down that far
            what[i], t = 2, (step_m - origin[1]) / dz
        elif dz < 0:  # down to the ground before the riser
            what[i], t = 0, -origin[1] / dz
        else:
            continue
        depth[i] = t  # rays are (1, ., dz) in the camera frame, so t is the z-depth
    return what, depth


def view(name: str, width: int, height: int, hfov_deg: float, args: argparse.Namespace) -> dict:
    """The figures of one camera."""
    focal = focal_from_hfov(width, hfov_deg)
    rays = row_rays(height, focal, P1.camera_pitch_rad)
    base_z = InitStateCfg().base_height_m
    origin = np.array([P1.camera_pos_m[0], base_z + P1.camera_pos_m[2]])
    ground = [origin[0] - origin[1] * dx / dz for dx, dz in rays if dz < 0]
    far_what, far_depth = first_hits(origin, rays, 1e9, 0.0)
    first_seen = None
    for x in np.arange(3.0, 0.0, -0.01):  # walking up to the step: the first distance it fills a row
        if (first_hits(origin, rays, float(x), args.step_m)[0] >= 1).any():
            first_seen = float(x)
            break
    rows = {}
    for x in (first_seen, 0.5):
        if x is not None:
            what, _ = first_hits(origin, rays, x, args.step_m)
            rows[f"{x:.2f} m"] = {"riser_rows": int((what == 1).sum()), "top_rows": int((what == 2).sum())}
    return {
        "camera": name,
        "pixels": [width, height],
        "fov_deg": [hfov_deg, math.degrees(2 * math.atan((height - 1) / 2 / focal))],
        "ground_seen_m": [min(ground), max(ground)],
        "farthest_z_depth_m": float(far_depth[far_what == 0].max()),
        "clip_m": DepthCameraCfg().far_m,
        "step_first_seen_m": first_seen,
        "warning_s_at_speed": None if first_seen is None else first_seen / args.speed_m_s,
        "step_rows": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-m", type=float, default=0.15)
    ap.add_argument("--speed-m-s", type=float, default=0.5)
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    cam = DepthCameraCfg()
    results = [
        view("training camera", cam.width, cam.height, cam.hfov_deg, args),
        view("D435i depth stream", 848, 480, 87.0, args),
    ]
    for r in results:
        seen = r["step_first_seen_m"]
        print(
            f"{r['camera']:<19} {r['pixels'][0]}x{r['pixels'][1]}, {r['fov_deg'][0]:.0f} x {r['fov_deg'][1]:.0f} deg: "
            f"ground {r['ground_seen_m'][0]:.2f}-{r['ground_seen_m'][1]:.2f} m ahead, farthest z-depth "
            f"{r['farthest_z_depth_m']:.2f} m (clip {r['clip_m']} m); a {args.step_m * 100:.0f} cm step shows from "
            f"{seen:.2f} m ({r['warning_s_at_speed']:.1f} s at {args.speed_m_s} m/s); rows {r['step_rows']}"
        )
    settings = {
        "step_m": args.step_m,
        "speed_m_s": args.speed_m_s,
        "base_height_m": InitStateCfg().base_height_m,
        "camera_pos_m": list(P1.camera_pos_m),
        "camera_pitch_rad": P1.camera_pitch_rad,
    }
    write_results(args.out, settings, cameras=results)


if __name__ == "__main__":
    main()

"""A teacher's privileged inputs in a plain MuJoCo course: the simulator's truth, which no robot measures.

The teachers read, after o_t, the true base velocity, the physics parameters, the feet's contacts,
a height map and the terrain type (``policy.json`` ``privileged``, written by ``vmts export``). No
robot measures them, so a teacher never deploys; but a course scene knows them all, so a teacher
can walk the courses its students walk. What a student fails where its teacher crosses is the
distillation's to close; what both fail is the teacher's.

Computed as the training env does (:mod:`vmts.envs.observations`): the height map from the
course's ground profile under the grid points (the env reads its terrain's heights too, rather than
ray casting), without the training's map noise or grid shift; the physics parameters nominal (no
payload or CoM shift, the scene's contact friction, unit gain factors, no delay: what the course
scene simulates); the terrain type that of the obstacle nearest the base (a training tile has one
type over its whole area, its flat platform included). :class:`HeldMap` ages the map as a
student's depth frames are aged, to ask what a teacher loses with a student's view of time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from vmts.deploy.courses import Course
from vmts.deploy.metadata import MetadataError, PolicyMetadata


@dataclass(frozen=True)
class PrivilegedSpec:
    """How to compute a teacher's privileged terms (``policy.json`` ``privileged``)."""

    lin_vel_scale: float
    contact_threshold_n: float
    grid_b: np.ndarray
    """[P, 2] height-map points (m) in the yaw frame (x forward, y left), in the observation's order."""
    offset_m: float
    clip_m: float
    scale: float
    categories: tuple[str, ...]
    type_category: dict[str, str]
    """Tile type (``plane``, ``slope_up``, ...) -> its category, one of ``categories``."""

    @staticmethod
    def of_policy(meta: PolicyMetadata) -> PrivilegedSpec:
        """The spec of a teacher's ``policy.json``.

        Raises:
            MetadataError: the section is missing or malformed (the field is named).
        """
        w = f"{meta.path}: privileged"
        p = meta.raw.get("privileged")
        if not isinstance(p, dict):
            raise MetadataError(f"{w} is missing: re-export the teacher with this version of vmts export")
        try:
            hm = p["height_map"]
            sx, sy, res = int(hm["size_x"]), int(hm["size_y"]), float(hm["resolution_m"])
            xs = (np.arange(sx) - (sx - 1) / 2) * res
            ys = (np.arange(sy) - (sy - 1) / 2) * res
            gx, gy = np.meshgrid(xs, ys, indexing="ij")  # point k = i * size_y + j
            spec = PrivilegedSpec(
                lin_vel_scale=float(p["base_lin_vel"]["scale"]),
                contact_threshold_n=float(p["foot_contact"]["threshold_n"]),
                grid_b=np.stack([gx.ravel(), gy.ravel()], axis=1),
                offset_m=float(hm["offset_m"]),
                clip_m=float(hm["clip_m"]),
                scale=float(hm["scale"]),
                categories=tuple(p["terrain_type"]["categories"]),
                type_category=dict(p["terrain_type"]["type_category"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise MetadataError(f"{w}: {type(exc).__name__} {exc}") from exc
        sizes = dict(meta.privileged_terms)
        expected = {"height_map": len(spec.grid_b), "terrain_type": len(spec.categories)}
        for term, size in expected.items():
            if term in sizes and sizes[term] != size:
                raise MetadataError(f"{w}: inputs[obs] has {term} of size {sizes[term]}, the section gives {size}")
        return spec


def course_terrain_type(course: Course, x_m: float) -> str:
    """The tile type (``vmts.terrain.tile_types``) a teacher is told at ``x_m`` (m) along a course.

    The type of the obstacle nearest to ``x_m`` (0 m away on it): a ramp is ``slope_up`` or
    ``slope_down``, a step or stairs ``stairs_up`` or ``stairs_down``; ``plane`` on a course
    without obstacles.
    """
    if not course.obstacles:
        return "plane"
    ob = min(course.obstacles, key=lambda o: max(o.start_m - x_m, 0.0, x_m - o.end_m))
    kind = "slope" if ob.kind == "ramp" else "stairs"
    return f"{kind}_{'up' if ob.rise_m > 0 else 'down'}"


def height_map(
    spec: PrivilegedSpec, course: Course, base_pos_w: np.ndarray, yaw_rad: float, flat: bool = False
) -> np.ndarray:
    """[P] clip(base_z - offset - h, +-clip) * scale at the grid points turned by the base's yaw.

    ``base_pos_w``: [3] the base position (m); h: the course's ground height under each point (m),
    or with ``flat`` the height under the base at every point.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    x_w = base_pos_w[0] + c * spec.grid_b[:, 0] - s * spec.grid_b[:, 1]
    if flat:
        x_w = np.full_like(x_w, base_pos_w[0])
    rel = base_pos_w[2] - spec.offset_m - course.ground_height(x_w)
    return (np.clip(rel, -spec.clip_m, spec.clip_m) * spec.scale).astype(np.float32)


def contact_friction(model: mujoco.MjModel) -> float:
    """The sliding friction of the feet on the course (MuJoCo takes the larger of the two geoms')."""
    return float(max(model.geom("foot_L").friction[0], model.geom("course_floor").friction[0]))


def privileged_inputs(
    spec: PrivilegedSpec,
    course: Course,
    data: mujoco.MjData,
    foot_force_n: np.ndarray,
    friction: float,
    flat_map: bool = False,
) -> dict[str, np.ndarray]:
    """Each privileged term of the current state, by name (the runner orders them as ``policy.json``).

    Args:
        spec: The teacher's ``privileged`` section.
        course: The scene's course.
        data: The scene's state (free joint first: base position, quaternion (w, x, y, z), then
            world linear and base angular velocity).
        foot_force_n: [2] (left, right) the feet's highest normal force (N) over the policy step.
        friction: The feet's contact friction (:func:`contact_friction`).
        flat_map: Give the map of level ground at the height under the base instead of the
            course's (the teacher's eyes shut).
    """
    quat = data.qpos[3:7]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    v_b = rot.reshape(3, 3).T @ data.qvel[0:3]  # world -> base frame
    w, x, y, z = quat
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    category = spec.type_category[course_terrain_type(course, float(data.qpos[0]))]
    return {
        "base_lin_vel": (v_b * spec.lin_vel_scale).astype(np.float32),
        "physics_params": np.array([0.0, 0.0, 0.0, 0.0, friction, 1.0, 1.0, 0.0], dtype=np.float32),
        "foot_contact": (np.asarray(foot_force_n) > spec.contact_threshold_n).astype(np.float32),
        "height_map": height_map(spec, course, data.qpos[0:3], yaw, flat_map),
        "terrain_type": np.eye(len(spec.categories), dtype=np.float32)[spec.categories.index(category)],
    }


class HeldMap:
    """A teacher's height map refreshed as a camera's frames reach a student (:class:`vmts.deploy.depth.DepthInput`).

    At step 0 the map of step 0; then at each step k with k % ``period_steps`` == 0 the map of
    that step (``latency_periods`` 0) or of a period earlier (1), held in between. (1, 0): every
    step's own map, as the teacher trained; a student's camera (``policy.json`` depth) is (5, 1).
    """

    def __init__(self, period_steps: int, latency_periods: int) -> None:
        self.period, self.latency = period_steps, latency_periods
        self.latest: np.ndarray | None = None
        self.shown: np.ndarray | None = None

    def update(self, k: int, fresh: np.ndarray) -> np.ndarray:
        """The map the teacher reads at policy step ``k`` (0 first) given this step's ``fresh`` one."""
        if k == 0 or self.shown is None or self.latest is None:
            self.latest = self.shown = fresh
        elif k % self.period == 0:
            self.shown = self.latest if self.latency == 1 else fresh
            self.latest = fresh
        return self.shown

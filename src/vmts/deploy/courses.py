"""Sim-to-sim courses: a ground profile along +x (flat runs, steps, ramps, stairs) from a small TOML file.

A course is walked straight ahead: the robot starts at x = 0 on a flat run, facing +x, with a fixed
velocity command, and the ground under it is a sequence of segments:

- ``flat``: ``length_m`` of level ground;
- ``step``: a vertical riser of ``rise_m`` (negative: a step down);
- ``ramp``: an incline of ``angle_deg`` (negative: down) over ``length_m`` of horizontal run;
- ``stairs``: ``count`` steps of ``rise_m`` (negative: down) and ``tread_m``.

Every segment but ``flat`` is an obstacle; ``vmts sim2sim`` reports which were crossed. The file::

    name = "step_15cm"
    command = [0.4, 0.0]     # v_x, v_y (m/s); the heading is held at 0 as training's heading command
    duration_s = 20.0
    segments = [
      { kind = "flat", length_m = 2.0 },
      { kind = "step", rise_m = 0.15 },
      { kind = "flat", length_m = 1.5 },
      { kind = "step", rise_m = -0.15 },
      { kind = "flat", length_m = 4.0 },
    ]

Courses shipped with the package (``--course NAME``): :data:`SHIPPED`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from vmts.errors import ConfigError

COURSE_DIR = Path(__file__).with_name("courses")
"""The shipped course files."""

SHIPPED = ("flat", "step_10cm", "step_15cm", "ramp_20deg", "ramp_30deg", "stairs")
"""Names of the shipped courses (``COURSE_DIR / f"{name}.toml"``)."""

SEGMENT_KEYS = {
    "flat": {"length_m"},
    "step": {"rise_m"},
    "ramp": {"angle_deg", "length_m"},
    "stairs": {"count", "rise_m", "tread_m"},
}
COURSE_KEYS = {"name", "description", "command", "duration_s", "width_m", "segments"}
LIMITS: dict[str, float] = {"rise_m": 0.5, "angle_deg": 45.0, "length_m": 50.0, "count": 30, "total_m": 100.0}
"""What a course may ask of the P1: steps of at most 0.5 m, ramps up to 45 deg, 100 m in all."""
TREAD_RANGE_M = (0.1, 2.0)
"""A stair tread's depth, from and to (m)."""

BEHIND_M = 1.0
"""Level ground behind the start (the robot spawns 1 m from the course's back edge)."""


class CourseError(ConfigError):
    """A course file that cannot be built; the message names the key and what was expected."""


@dataclass(frozen=True)
class Piece:
    """A straight piece of the ground profile from (x0, z0) to (x1, z1) (m); vertical if x0 == x1."""

    x0: float
    x1: float
    z0: float
    z1: float


@dataclass(frozen=True)
class Obstacle:
    """One non-flat segment: where it lies along x and what it is."""

    index: int
    kind: str
    label: str
    start_m: float
    end_m: float
    rise_m: float = 0.0
    """Height gained over the obstacle (m; negative: it goes down)."""


@dataclass(frozen=True)
class Course:
    """A parsed course: its profile, obstacles, command and duration."""

    name: str
    command: tuple[float, float]
    duration_s: float
    width_m: float
    pieces: tuple[Piece, ...]
    obstacles: tuple[Obstacle, ...]

    @property
    def end_m(self) -> float:
        """The course's far end along x (m)."""
        return self.pieces[-1].x1

    def ground_height(self, x: np.ndarray | float) -> np.ndarray:
        """Ground height (m) under positions x (m) along the course (level beyond both ends)."""
        x = np.asarray(x, dtype=float)
        z = np.where(x > self.pieces[-1].x1, self.pieces[-1].z1, self.pieces[0].z0)
        for p in self.pieces:
            if p.x1 > p.x0:
                inside = (x >= p.x0) & (x <= p.x1)
                z = np.where(inside, p.z0 + (x - p.x0) / (p.x1 - p.x0) * (p.z1 - p.z0), z)
        return z


def load_course(course: str | Path) -> Course:
    """A shipped course by name, or a course file.

    Raises:
        CourseError: an unknown name, a missing or malformed file, an unknown key, a value out of
            range, or an obstacle the command does not reach within the duration (one line).
    """
    path = Path(course)
    if not path.suffix and str(course) in SHIPPED:
        path = COURSE_DIR / f"{course}.toml"
    if not path.is_file():
        raise CourseError(f"course {str(course)!r}: no such file, nor a shipped course ({', '.join(SHIPPED)})")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CourseError(f"course {path}: not TOML ({exc})") from exc
    return parse_course(raw, str(path))


def _number(d: dict, key: str, where: str, lo: float, hi: float) -> float:
    v = d.get(key)
    if not isinstance(v, int | float) or isinstance(v, bool) or not lo <= v <= hi:
        raise CourseError(f"{where}: {key} must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def parse_course(raw: dict, where: str = "course") -> Course:
    """Build a :class:`Course` from its parsed TOML table (see the module docstring); raises CourseError."""
    unknown = set(raw) - COURSE_KEYS
    if unknown:
        raise CourseError(f"{where}: unknown key(s) {sorted(unknown)}; expected {sorted(COURSE_KEYS)}")
    command = raw.get("command", [0.4, 0.0])
    numbers = isinstance(command, list) and all(isinstance(c, int | float) and not isinstance(c, bool) for c in command)
    if not (numbers and len(command) == 2 and all(abs(c) <= 1.5 for c in command)):
        raise CourseError(f"{where}: command must be [v_x, v_y] in m/s, each within +-1.5, got {command!r}")
    duration = _number(raw, "duration_s", where, 1.0, 600.0) if "duration_s" in raw else 20.0
    width = _number(raw, "width_m", where, 0.5, 20.0) if "width_m" in raw else 3.0
    segments = raw.get("segments")
    if not isinstance(segments, list) or not segments:
        raise CourseError(f"{where}: segments must be a non-empty list of tables, got {segments!r}")
    x, z = -BEHIND_M, 0.0
    pieces, obstacles = [Piece(x, 0.0, 0.0, 0.0)], []
    x = 0.0
    for i, seg in enumerate(segments):
        w = f"{where}: segments[{i}]"
        kind = seg.get("kind") if isinstance(seg, dict) else None
        if kind not in SEGMENT_KEYS:
            raise CourseError(f"{w}: kind must be one of {sorted(SEGMENT_KEYS)}, got {kind!r}")
        extra = set(seg) - SEGMENT_KEYS[kind] - {"kind"}
        missing = SEGMENT_KEYS[kind] - set(seg)
        if extra or missing:
            raise CourseError(
                f"{w} ({kind}): unknown key(s) {sorted(extra)} / missing {sorted(missing)}; "
                f"expected {sorted(SEGMENT_KEYS[kind])}"
            )
        start, z_start = x, z
        if kind == "flat":
            length = _number(seg, "length_m", w, 0.05, LIMITS["length_m"])
            pieces.append(Piece(x, x + length, z, z))
            x += length
            continue
        if kind == "step":
            rise = _number(seg, "rise_m", w, -LIMITS["rise_m"], LIMITS["rise_m"])
            pieces.append(Piece(x, x, z, z + rise))
            z += rise
            label = f"step {'up' if rise > 0 else 'down'} {abs(rise) * 100:.0f} cm"
        elif kind == "ramp":
            angle = _number(seg, "angle_deg", w, -LIMITS["angle_deg"], LIMITS["angle_deg"])
            length = _number(seg, "length_m", w, 0.1, LIMITS["length_m"])
            rise = length * math.tan(math.radians(angle))
            pieces.append(Piece(x, x + length, z, z + rise))
            x, z = x + length, z + rise
            label = f"ramp {'up' if angle > 0 else 'down'} {abs(angle):.0f} deg"
        else:
            count = int(_number(seg, "count", w, 1, LIMITS["count"]))
            rise = _number(seg, "rise_m", w, -LIMITS["rise_m"], LIMITS["rise_m"])
            lo, hi = TREAD_RANGE_M
            tread = _number(seg, "tread_m", w, lo, hi)
            for k in range(count):
                pieces.append(Piece(x, x, z, z + rise))
                z += rise
                if k < count - 1:
                    pieces.append(Piece(x, x + tread, z, z))
                    x += tread
            label = f"stairs {'up' if rise > 0 else 'down'} {count} x {abs(rise) * 100:.0f} cm"
        obstacles.append(Obstacle(i, kind, label, start, x, z - z_start))
    if x > LIMITS["total_m"]:
        raise CourseError(f"{where}: the course is {x:.1f} m long, more than {LIMITS['total_m']} m")
    reach = math.hypot(*command) * duration
    for ob in obstacles:
        if ob.start_m > reach:
            raise CourseError(
                f"{where}: segments[{ob.index}] ({ob.label}) starts at {ob.start_m:.1f} m, beyond the "
                f"{reach:.1f} m that the command {command} m/s reaches in {duration:.0f} s"
            )
    pieces.append(Piece(x, x + 2.0, z, z))  # level ground past the end
    name = raw.get("name", Path(where).stem)
    return Course(str(name), (float(command[0]), float(command[1])), duration, width, tuple(pieces), tuple(obstacles))


def add_course_to_spec(spec: mujoco.MjSpec, course: Course) -> None:
    """The course's ground as boxes (level runs, treads) and tilted boxes (ramps) on a floor plane.

    Every box reaches down to the floor plane under the lowest point, so there is no gap under
    a ramp; the floor catches a robot that walks off the side.
    """
    zs = [p.z0 for p in course.pieces] + [p.z1 for p in course.pieces]
    bottom = min(zs) - 0.5
    floor = spec.worldbody.add_geom()
    floor.name, floor.type = "course_floor", mujoco.mjtGeom.mjGEOM_PLANE
    floor.size, floor.pos = [50.0, 50.0, 0.1], [0.0, 0.0, bottom]
    half_w = course.width_m / 2
    for i, p in enumerate(course.pieces):
        if p.x1 <= p.x0:
            continue  # a riser: the boxes on both sides make it
        top = min(p.z0, p.z1)
        box = spec.worldbody.add_geom()
        box.name, box.type = f"course_{i}", mujoco.mjtGeom.mjGEOM_BOX
        box.size = [(p.x1 - p.x0) / 2, half_w, (top - bottom) / 2]
        box.pos = [(p.x0 + p.x1) / 2, 0.0, (top + bottom) / 2]
        if p.z1 != p.z0:  # a ramp: a tilted slab whose top face is the incline
            run, rise = p.x1 - p.x0, p.z1 - p.z0
            angle = math.atan2(rise, run)
            thick = 0.1
            slab = spec.worldbody.add_geom()
            slab.name, slab.type = f"course_{i}_ramp", mujoco.mjtGeom.mjGEOM_BOX
            slab.size = [math.hypot(run, rise) / 2, half_w, thick / 2]
            mid = np.array([(p.x0 + p.x1) / 2, 0.0, (p.z0 + p.z1) / 2])
            normal = np.array([-math.sin(angle), 0.0, math.cos(angle)])
            slab.pos = (mid - normal * thick / 2).tolist()
            slab.quat = [math.cos(-angle / 2), 0.0, math.sin(-angle / 2), 0.0]  # about +y: x tilts up by angle
    for g in spec.worldbody.geoms:
        if g.name.startswith("course"):
            g.contype, g.conaffinity = 1, 2  # the training ground's collision classes (p1.xml)
            g.friction = [1.0, 0.005, 0.0001]
            g.rgba = [0.55, 0.55, 0.5, 1.0] if g.name != "course_floor" else [0.3, 0.3, 0.32, 1.0]

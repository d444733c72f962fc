"""``policy.json``: what a robot needs besides the ONNX graph, and the one reader that checks it.

The file is written by ``vmts export`` (:func:`vmts.deploy.export.deployment_metadata`) and read by
every consumer (the policy runner, ``vmts sim2sim``, ``vmts deploy``) through
:func:`read_policy_metadata`, which checks the schema version, the robot, the joint order and the
sizes of every input against each other and fails with one line naming the field. A deployer never
needs the source: each quantity states its unit, frame, order and formula (``SCHEMA_VERSION`` 2).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vmts.errors import ConfigError

SCHEMA_VERSION = 2
"""Version of the ``policy.json`` layout this code writes and reads."""

PROPRIO_TERMS: tuple[tuple[str, int], ...] = (
    ("base_ang_vel", 3),
    ("projected_gravity", 3),
    ("joint_pos", 6),
    ("joint_vel", 6),
    ("last_action", 6),
    ("commands", 3),
    ("gait_phase", 2),
)
"""The proprioceptive observation o_t, in order: what a deployable policy reads of the robot."""

MEASURED_GROUPS = frozenset({"policy", "proprio_history", "depth"})
"""Observation groups a robot measures itself; an actor reading any other (a teacher's privileged
physics, height map or terrain type) cannot be deployed."""


class MetadataError(ConfigError):
    """A ``policy.json`` that cannot drive a robot; the message names the field."""


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: image size (pixels) and focal lengths and principal point (pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class DepthSpec:
    """The depth input of a vision policy (``policy.json`` ``depth``)."""

    frames: int
    """Frames in the input, oldest first."""
    intrinsics: Intrinsics
    """The pinhole (pixels) of the image the policy reads: its width, height, focal lengths, centre."""
    near_m: float
    far_m: float
    """Clip range; a pixel without a return reads as ``far_m``."""
    update_period_steps: int
    """A new frame reaches the policy every this many policy steps."""
    latency_frames: int
    """0: the frame captured at that step; 1: the one captured a period earlier."""
    mount_pos_m: tuple[float, float, float]
    mount_pitch_rad: float


@dataclass(frozen=True)
class PolicyMetadata:
    """The checked contents of a ``policy.json`` (the raw dict is kept in ``raw``)."""

    path: Path
    method: str
    joint_names: tuple[str, ...]
    default_joint_pos_rad: tuple[float, ...]
    joint_limits_rad: tuple[tuple[float, float], ...]
    action_scale: float
    action_clip: float
    kp: float
    kd: float
    effort_limit_n_m: float
    control_dt_s: float
    gait_period_s: float
    obs_scales: dict[str, Any]
    command_scale: tuple[float, float, float]
    command_ranges: dict[str, tuple[float, float]]
    input_names: tuple[str, ...]
    obs_size: int
    history_length: int
    hidden_state_shape: tuple[int, ...] | None
    depth: DepthSpec | None
    actor_groups: tuple[str, ...]
    raw: dict
    privileged_terms: tuple[tuple[str, int], ...] = ()
    """(term, size) of each input of ``obs`` after o_t that no robot measures (a teacher's
    ``privileged``, ``height_map`` and ``terrain_type`` terms), in order; () for a deployable policy."""

    @property
    def is_deployable(self) -> bool:
        """True when the actor reads only what the robot measures (no privileged input)."""
        return set(self.actor_groups) <= MEASURED_GROUPS


def _get(d: dict, key: str, where: str, kind: type | tuple[type, ...]) -> Any:  # JSON values
    if not isinstance(d, dict) or key not in d:
        raise MetadataError(f"{where}.{key} is missing")
    value = d[key]
    if kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise MetadataError(f"{where}.{key} must be {_kind_name(kind)}, got {value!r}")
    return value


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {float: "a number", int: "an integer", str: "a string", list: "a list", dict: "an object"}
    if isinstance(kind, tuple):
        return " or ".join(names.get(k, k.__name__) for k in kind)
    return names.get(kind, kind.__name__)


def _two(v: tuple[float, ...]) -> tuple[float, float]:
    """A pair that :func:`_numbers` checked to have 2 entries."""
    return v[0], v[1]


def _three(v: tuple[float, ...]) -> tuple[float, float, float]:
    """A triple that :func:`_numbers` checked to have 3 entries."""
    return v[0], v[1], v[2]


def _numbers(d: dict, key: str, where: str, n: int | None = None) -> tuple[float, ...]:
    values = _get(d, key, where, list)
    bad = [v for v in values if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v))]
    if bad or (n is not None and len(values) != n):
        size = f"{n} numbers" if n is not None else "numbers"
        raise MetadataError(f"{where}.{key} must be a list of {size}, got {values!r}")
    return tuple(float(v) for v in values)


def read_policy_metadata(
    policy: str | Path, robot: str = "p1", joint_names: tuple[str, ...] | None = None
) -> PolicyMetadata:
    """Read and check ``policy.json`` (a file, or a folder holding it).

    Args:
        policy: ``policy.json`` or the export folder.
        robot: The robot it must be for.
        joint_names: The robot's joint order the caller drives (default: the P1's); a policy of
            another order is refused, since its actions would go to the wrong joints.

    Raises:
        MetadataError: a missing file, another schema version or robot, a joint order that is not the
            robot's, or a field missing or of the wrong type or size (one line naming it).
    """
    from vmts.robots.p1 import P1

    path = Path(policy)
    if path.is_dir():
        path = path / "policy.json"
    if not path.is_file():
        raise MetadataError(f"{path}: no such file (expected the policy.json that vmts export writes)")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise MetadataError(f"{path}: not JSON ({exc})") from exc
    version = raw.get("schema_version") if isinstance(raw, dict) else None
    if version != SCHEMA_VERSION:
        raise MetadataError(
            f"{path}: schema_version {version!r}, expected {SCHEMA_VERSION} (re-export the checkpoint with vmts export)"
        )
    where = "policy.json"
    method = _get(raw, "method", where, str)
    rob = _get(raw, "robot", where, dict)
    name = _get(rob, "name", f"{where}.robot", str)
    if name != robot:
        raise MetadataError(f"{where}.robot.name is {name!r}, expected {robot!r}")
    names = tuple(_get(rob, "joint_names", f"{where}.robot", list))
    expected = tuple(joint_names or P1.joint_names)
    if names != expected:
        raise MetadataError(f"{where}.robot.joint_names is {list(names)}, expected the robot's order {list(expected)}")
    nj = len(names)
    limits = _get(rob, "joint_limits_rad", f"{where}.robot", list)
    pairs = all(
        isinstance(x, list) and len(x) == 2 and all(isinstance(v, int | float) and math.isfinite(v) for v in x)
        for x in limits
    )
    if len(limits) != nj or not pairs or any(lo >= hi for lo, hi in limits):
        raise MetadataError(f"{where}.robot.joint_limits_rad must be {nj} finite [low, high] pairs, got {limits!r}")
    for key in ("action_scale", "action_clip", "kp_n_m_per_rad", "effort_limit_n_m"):
        if not _get(rob, key, f"{where}.robot", float) > 0:
            raise MetadataError(f"{where}.robot.{key} must be > 0, got {rob[key]!r}")
    if not _get(rob, "kd_n_m_s_per_rad", f"{where}.robot", float) >= 0:
        raise MetadataError(f"{where}.robot.kd_n_m_s_per_rad must be >= 0, got {rob['kd_n_m_s_per_rad']!r}")
    if not _get(raw, "control_dt_s", where, float) > 0:
        raise MetadataError(f"{where}.control_dt_s must be > 0, got {raw['control_dt_s']!r}")
    obs = _get(raw, "observation", where, dict)
    groups = tuple(_get(obs, "groups", f"{where}.observation", list))
    measured = set(groups) <= MEASURED_GROUPS
    scales = _get(obs, "scales", f"{where}.observation", dict)
    for key in ("ang_vel", "joint_pos", "joint_vel"):
        _get(scales, key, f"{where}.observation.scales", float)
    terms = _get(obs, "terms", f"{where}.observation", list)
    layout = tuple((_get(t, "name", f"{where}.observation.terms", str), _get(t, "size", "term", int)) for t in terms)
    if layout != PROPRIO_TERMS and measured:
        raise MetadataError(
            f"{where}.observation.terms is {[list(t) for t in layout]}, expected {[list(t) for t in PROPRIO_TERMS]}"
        )
    inputs = _get(raw, "inputs", where, list)
    input_names = tuple(_get(i, "name", f"{where}.inputs", str) for i in inputs)
    shapes = {i["name"]: list(_get(i, "shape", f"{where}.inputs[{i['name']}]", list)) for i in inputs}
    obs_size = sum(k for _, k in layout)
    if measured and shapes.get("obs") != [1, obs_size]:
        raise MetadataError(f"{where}.inputs[obs].shape is {shapes.get('obs')}, expected [1, {obs_size}]")
    privileged: tuple[tuple[str, int], ...] = ()
    if not measured:  # a teacher: o_t first, then what the simulator alone knows
        entry = next((i for i in inputs if i.get("name") == "obs"), {})
        full = _get(entry, "layout", f"{where}.inputs[obs]", list)
        rows = [
            (_get(t, "group", "layout", str), _get(t, "term", "layout", str), _get(t, "size", "layout", int))
            for t in full
        ]
        head = tuple((t, k) for g, t, k in rows if g == "policy")
        if head != PROPRIO_TERMS or [g for g, _, _ in rows[: len(head)]] != ["policy"] * len(head):
            want = [list(t) for t in PROPRIO_TERMS]
            raise MetadataError(f"{where}.inputs[obs].layout must start with o_t's terms {want}")
        privileged = tuple((t, k) for g, t, k in rows[len(head) :])
        total = sum(k for _, _, k in rows)
        if shapes.get("obs") != [1, total]:
            raise MetadataError(f"{where}.inputs[obs].shape is {shapes.get('obs')}, expected [1, {total}] (its layout)")
    gait = _get(raw, "gait", where, dict)
    if not _get(gait, "period_s", f"{where}.gait", float) > 0:
        raise MetadataError(f"{where}.gait.period_s must be > 0, got {gait['period_s']!r}")
    cmd = _get(raw, "commands", where, dict)
    ranges = {k: _two(_numbers(cmd, k, f"{where}.commands", 2)) for k in ("lin_vel_x", "lin_vel_y", "ang_vel_yaw")}
    history = 0
    depth = None
    hidden = None
    if "proprio_history" in input_names:
        hist = _get(raw, "history", where, dict)
        history = _get(hist, "length", f"{where}.history", int)
        if shapes["proprio_history"] != [1, history, obs_size]:
            raise MetadataError(
                f"{where}.inputs[proprio_history].shape is {shapes['proprio_history']}, "
                f"expected [1, {history}, {obs_size}] (history.length x the observation)"
            )
    if "h_in" in input_names:
        hidden = tuple(_get(_get(raw, "hidden_state", where, dict), "shape", f"{where}.hidden_state", list))
        if list(hidden) != shapes["h_in"] or not all(isinstance(n, int) and n > 0 for n in hidden):
            want = shapes["h_in"]
            raise MetadataError(f"{where}.hidden_state.shape is {list(hidden)}, expected inputs[h_in]'s {want}")
    if "depth" in input_names:
        d = _get(raw, "depth", where, dict)
        w = f"{where}.depth"
        intr = _get(d, "intrinsics", w, dict)
        clip = _numbers(d, "clip_m", w, 2)
        depth = DepthSpec(
            frames=_get(d, "frames", w, int),
            intrinsics=Intrinsics(
                width=_get(d, "width", w, int),
                height=_get(d, "height", w, int),
                fx=float(_get(intr, "fx", f"{w}.intrinsics", float)),
                fy=float(_get(intr, "fy", f"{w}.intrinsics", float)),
                cx=float(_get(intr, "cx", f"{w}.intrinsics", float)),
                cy=float(_get(intr, "cy", f"{w}.intrinsics", float)),
            ),
            near_m=clip[0],
            far_m=clip[1],
            update_period_steps=_get(d, "update_period_steps", w, int),
            latency_frames=_get(d, "latency_frames", w, int),
            mount_pos_m=_three(_numbers(_get(d, "camera", w, dict), "mount_pos_m", f"{w}.camera", 3)),
            mount_pitch_rad=float(_get(_get(d, "camera", w, dict), "mount_pitch_rad", f"{w}.camera", float)),
        )
        k = depth.intrinsics
        if shapes["depth"] != [1, depth.frames, k.height, k.width]:
            raise MetadataError(
                f"{where}.inputs[depth].shape is {shapes['depth']}, "
                f"expected [1, {depth.frames}, {k.height}, {k.width}] (depth.frames, height, width)"
            )
        sizes_ok = depth.frames >= 1 and k.width >= 1 and k.height >= 1 and k.fx > 0 and k.fy > 0
        timing_ok = depth.update_period_steps >= 1 and depth.latency_frames in (0, 1)
        if not (sizes_ok and timing_ok and 0 <= clip[0] < clip[1]):
            raise MetadataError(
                f"{w}: frames, width, height and focal lengths must be > 0, update_period_steps "
                f"{depth.update_period_steps} >= 1, latency_frames "
                f"{depth.latency_frames} 0 or 1, clip_m {list(clip)} 0 <= near < far"
            )
    return PolicyMetadata(
        path=path,
        method=method,
        joint_names=names,
        default_joint_pos_rad=_numbers(rob, "default_joint_pos_rad", f"{where}.robot", nj),
        joint_limits_rad=tuple((float(lo), float(hi)) for lo, hi in limits),
        action_scale=float(_get(rob, "action_scale", f"{where}.robot", float)),
        action_clip=float(_get(rob, "action_clip", f"{where}.robot", float)),
        kp=float(_get(rob, "kp_n_m_per_rad", f"{where}.robot", float)),
        kd=float(_get(rob, "kd_n_m_s_per_rad", f"{where}.robot", float)),
        effort_limit_n_m=float(_get(rob, "effort_limit_n_m", f"{where}.robot", float)),
        control_dt_s=float(_get(raw, "control_dt_s", where, float)),
        gait_period_s=float(_get(gait, "period_s", f"{where}.gait", float)),
        obs_scales=scales,
        command_scale=_three(_numbers(cmd, "scale", f"{where}.commands", 3)),
        command_ranges=ranges,
        input_names=input_names,
        obs_size=obs_size,
        history_length=history,
        hidden_state_shape=hidden,
        depth=depth,
        actor_groups=groups,
        raw=raw,
        privileged_terms=privileged,
    )

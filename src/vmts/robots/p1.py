"""Constants of the LimX P1 point-foot biped and the loader of its MJCF.

The numbers come from LimX's public description (model ``PF_P441C``, github
``limxdynamics/robot-description``) and from the paper's Table "Parameters Setup"; ``p1.xml``'s
header lists where the MJCF differs from LimX's and why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from vmts.errors import ConfigError

P1_XML = Path(__file__).with_name("p1.xml")
"""The P1's MJCF: a robot-only world (no ground); scenes add the terrain."""

JOINT_NAMES: tuple[str, ...] = ("abad_L", "hip_L", "knee_L", "abad_R", "hip_R", "knee_R")
"""Joint order used in observations, actions and exports."""

FOOT_NAMES: tuple[str, ...] = ("foot_L", "foot_R")
"""Foot bodies/sites, left first."""

TERMINATION_CONTACT_SENSORS: tuple[str, ...] = ("base_contact", "abad_L_contact", "abad_R_contact")
"""Touch sensors whose contact ends an episode (base or abad on the ground)."""

COLLISION_SENSORS: tuple[str, ...] = (
    "base_contact",
    "abad_L_contact",
    "abad_R_contact",
    "thigh_L_contact",
    "thigh_R_contact",
    "shank_L_contact",
    "shank_R_contact",
)
"""Touch sensors of every non-foot link, counted by the collision penalty."""

LEG_CAPSULES: tuple[str, ...] = ("thigh_L", "shank_L", "thigh_R", "shank_R")
"""Leg capsule geoms the depth camera can see (frame sensors ``<name>_pos`` / ``<name>_axis``)."""

FOOT_RADIUS_M = 0.032
"""Radius of the foot sphere; the contact point lies this far below the foot centre."""


@dataclass(frozen=True)
class P1Spec:
    """Control-relevant constants of the P1 (paper Table "Parameters Setup" and LimX configs)."""

    default_joint_pos_rad: tuple[float, ...] = (0.0,) * 6
    """Default joint angles [6]; the zero pose has bent knees (thigh and shank tilted 30 deg)."""
    kp_n_per_rad: float = 40.0
    """Proportional gain of the joint PD law."""
    kd_n_s_per_rad: float = 2.0
    """Derivative gain of the joint PD law."""
    action_scale: float = 0.25
    """PD target = default pose + action_scale * action."""
    effort_limit_nm: float = 80.0
    """Torque limit of every joint."""
    velocity_limit_rad_s: float = 15.0
    """Velocity limit of every joint."""
    total_mass_kg: float = 18.8
    """Approximate total mass quoted by the public description."""
    zero_pose_base_height_m: float = 0.64
    """Height of the base origin over flat ground with all joints at zero."""
    camera_pos_m: tuple[float, float, float] = (0.11567, 0.0267, -0.09531)
    """D435i mount in the base frame."""
    camera_pitch_rad: float = 1.0638
    """D435i pitch (down) about the base y axis."""
    joint_names: tuple[str, ...] = field(default=JOINT_NAMES)
    """Joint order."""


P1 = P1Spec()
"""The one P1 specification (immutable)."""

ROBOTS: dict[str, Path] = {"p1": P1_XML}
"""Known robots by name."""


def robot_xml(name: str) -> Path:
    """Return the MJCF path of a known robot.

    Raises:
        ConfigError: the robot name is unknown.

    """
    if name not in ROBOTS:
        raise ConfigError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}")
    return ROBOTS[name]


def load_robot_spec(name: str = "p1") -> mujoco.MjSpec:
    """Parse a robot's MJCF into an editable ``MjSpec`` (the scene builder adds the ground)."""
    return mujoco.MjSpec.from_file(str(robot_xml(name)))

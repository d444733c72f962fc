"""Configuration of the locomotion task: one dataclass tree, validated in one place.

Defaults follow the paper (Tables "Parameters Setup" and "Domain Randomization") and, where the
paper is silent, legged_gym / LimX's point-foot configs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from vmts.envs.rewards import REWARD_SETS, REWARD_TERMS, RewardParams
from vmts.errors import ConfigError
from vmts.sensors.depth_camera import DepthCameraCfg
from vmts.sensors.height_map import HeightMapCfg, check_height_map_cfg
from vmts.terrain.categories import CATEGORY_MAPS
from vmts.terrain.config import TerrainCfg, validate_terrain_cfg
from vmts.validation import check_once


@dataclass
class CommandsCfg:
    """Velocity commands, sampled uniformly and resampled during episodes."""

    lin_vel_x: tuple[float, float] = (-0.5, 0.5)
    """Forward velocity range (m/s)."""
    lin_vel_y: tuple[float, float] = (-0.2, 0.2)
    """Lateral velocity range (m/s)."""
    ang_vel_yaw: tuple[float, float] = (-0.5, 0.5)
    """Yaw rate range (rad/s)."""
    resampling_time_s: float = 10.0
    """Commands are resampled after this long (legged_gym: 10 s)."""
    heading_command: bool = True
    """Command a world heading and derive the yaw rate from the heading error (legged_gym's
    ``heading_command``); False: the yaw rate is drawn from ``ang_vel_yaw`` directly."""
    heading_rad: tuple[float, float] = (-math.pi, math.pi)
    """Range of commanded headings (rad, world frame)."""
    heading_stiffness: float = 0.5
    """Yaw-rate command per radian of heading error (1/s; legged_gym: 0.5), clipped to ``ang_vel_yaw``."""


@dataclass
class NoiseCfg:
    """Uniform observation noise, in the units of each quantity (before scaling)."""

    enabled: bool = True
    """Add noise to the actor's observations."""
    ang_vel: float = 0.2
    """rad/s."""
    gravity: float = 0.05
    """Projected gravity (unitless)."""
    joint_pos: float = 0.01
    """rad."""
    joint_vel: float = 1.5
    """rad/s."""


@dataclass
class ObsScalesCfg:
    """Observation scales of the field (legged_gym)."""

    lin_vel: float = 2.0
    ang_vel: float = 0.25
    joint_pos: float = 1.0
    joint_vel: float = 0.05
    commands: tuple[float, float, float] = (2.0, 2.0, 0.25)


@dataclass
class RandomizationCfg:
    """Domain randomization (paper Table "Domain Randomization")."""

    enabled: bool = True
    """Randomize the physical parameters at every reset."""
    payload_mass_kg: tuple[float, float] = (-1.0, 2.0)
    """Mass added to the base."""
    com_shift_m: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-0.03, 0.03),
        (-0.02, 0.02),
        (-0.03, 0.03),
    )
    """Base centre-of-mass shift per axis."""
    kp_factor: tuple[float, float] = (0.8, 1.2)
    """Multiplier of Kp."""
    kd_factor: tuple[float, float] = (0.8, 1.2)
    """Multiplier of Kd."""
    friction: tuple[float, float] = (0.2, 1.6)
    """Friction coefficient drawn per robot; ``friction_combine`` makes it the contact's. (Restitution
    is not modelled: MuJoCo's soft contacts have no restitution coefficient.)"""
    friction_combine: str = "sampled"
    """How the drawn coefficient becomes the contact friction the engine applies (and the privileged
    observation reports): "sampled" (the contact's is the drawn value: every geom of the robot's world
    gets it) or "average" (the drawn value is the robot's material and ``ground_friction`` the
    ground's; the contact takes their mean). "average" is what the paper's range meant in its
    simulator: legged_gym, whose randomization the paper follows, sets the drawn value on the robot's
    shapes and 1.0 on the terrain, and Isaac Gym's PhysX averages the two by default, so its 0.2-1.6
    acts as 0.6-1.3. Under "sampled" over a quarter of the robots have less than tan(30 deg) = 0.58 and
    cannot stand on a 30 deg slope."""
    ground_friction: float = 1.0
    """The ground's friction coefficient under ``friction_combine = "average"`` (legged_gym's terrain)."""
    step_delay_s: tuple[float, float] = (0.0, 0.015)
    """Actuation latency, applied in whole 5 ms physics substeps (0..3)."""
    explicit_pd_prob: float = 0.0
    """Share of the robots (drawn at each reset) whose PD law the engine evaluates explicitly: the Euler
    integrator, so each substep's torque comes from the state at its start, as a motor driver computes
    it; the others' servos are integrated implicitly (implicitfast, the model's). The real P1's PD
    loops run in its drivers: a policy trained on both works on both (``vmts sim2sim --actuator``).
    CPU backend only (MuJoCo Warp shares one integrator across its worlds). Not in the privileged
    observation, whose layout teachers were trained with."""
    push_interval_s: float = 8.0
    """Push every robot this often; <= 0 disables pushes."""
    push_vel_xy_m_s: float = 0.5
    """Maximum xy velocity change of a push."""


@dataclass
class TerminationCfg:
    """When an episode ends early."""

    contact_force_n: float = 1.0
    """Base or abad contact above this force ends the episode."""
    max_tilt_rad: float = 1.0
    """Base tilt (from upright) above this ends the episode."""
    min_base_height_m: float = 0.25
    """Base lower than this over the ground ends the episode."""


@dataclass
class RewardsCfg:
    """Which reward terms are active and how they are combined."""

    reward_set: str = "paper"
    """Named weight set from ``vmts.envs.rewards.REWARD_SETS``: "paper" (the paper's table, the
    default of every method) or "cpu" (the compact legged_gym-scaled subset of the first blind runs)."""
    weights: dict[str, float] = field(default_factory=dict)
    """Overrides of single weights on top of the set, e.g. {"feet_air_time": 1.0}."""
    params: RewardParams = field(default_factory=RewardParams)
    """Constants of the terms."""
    scale_by_dt: bool = True
    """Multiply weights by the policy dt (legged_gym)."""
    only_positive: bool = True
    """Clip the total reward at 0 from below (legged_gym's ``only_positive_rewards``)."""
    contact_force_threshold_n: float = 5.0
    """A foot is in contact above this normal force."""

    def resolved_weights(self) -> dict[str, float]:
        """The set's weights with overrides applied, zero weights dropped."""
        merged = {**REWARD_SETS[self.reward_set], **self.weights}
        return {k: float(v) for k, v in merged.items() if float(v) != 0.0}


@dataclass
class InitStateCfg:
    """Randomized initial states."""

    base_height_m: float = 0.66
    """Spawn height of the base origin over the ground."""
    xy_range_m: float = 0.5
    """Spawn within +-this of the env origin."""
    joint_pos_range_rad: float = 0.1
    """Joint angles = default + U(-r, r)."""
    base_vel_range: float = 0.2
    """Base linear (m/s) and angular (rad/s) velocity U(-r, r)."""
    spawn_clearance_m: float = 0.01
    """A robot whose foot would start inside the ground is raised until its lowest sole is this
    far above the ground under it (forward kinematics of the sampled pose)."""


SIM_BACKENDS = ("mujoco_cpu", "mujoco_warp")
"""Physics backends (``vmts.sim``)."""


@dataclass
class SimCfg:
    """The physics backend."""

    backend: str = "mujoco_cpu"
    """"mujoco_cpu" (MuJoCo C, one model per robot in native threads) or
    "mujoco_warp" (MuJoCo Warp, all robots in one batched model on the env's device, an NVIDIA GPU or
    Warp's CPU; the curriculum's tiles as per-world terrain slots, see ``vmts.sim.warp_terrain``)."""
    nconmax: int = 32
    """mujoco_warp: contacts reserved per world."""
    njmax: int = 128
    """mujoco_warp: constraint rows reserved per world."""
    graph_capture: bool = True
    """mujoco_warp: replay the physics step as a captured Warp graph (a CUDA graph on a GPU; Warp captures
    on its CPU device too); a failed capture warns and falls back to plain kernel launches."""


@dataclass
class EnvCfg:
    """The locomotion task."""

    num_envs: int = 1024
    """Parallel robots."""
    robot: str = "p1"
    """Robot name (``vmts.robots.ROBOTS``)."""
    terrain: TerrainCfg = field(default_factory=TerrainCfg)
    """Ground: ``kind="flat"`` or the ``"curriculum"`` tile grid."""
    episode_length_s: float = 20.0
    """Episode length; reaching it is a timeout, not a termination."""
    sim_dt_s: float = 0.005
    """Physics step."""
    decimation: int = 4
    """Physics steps per policy step (policy at 50 Hz)."""
    gait_period_s: float = 0.5
    """Period T of the gait clock (paper: 0.5 s)."""
    nthread: int | None = None
    """Physics threads of the CPU backend; None = all cores."""
    sim: SimCfg = field(default_factory=SimCfg)
    """Physics backend."""
    seed: int = 0
    """Seed of every random draw of the env."""
    depth_camera: DepthCameraCfg = field(default_factory=DepthCameraCfg)
    """The student's ray-cast depth camera (off for teacher and blind training)."""
    height_map: HeightMapCfg = field(default_factory=HeightMapCfg)
    """Privileged height map of the critic and teacher (on flat ground too, where it is constant)."""
    terrain_categories: str = "paper"
    """Terrain category t_p of the teacher's gate: "paper" (one-hot of the paper's 4 categories plane /
    slope / rough / stairs, see ``vmts.terrain.categories.CATEGORY_MAPS``) or "types" (one-hot of the 7
    tile types)."""
    commands: CommandsCfg = field(default_factory=CommandsCfg)
    noise: NoiseCfg = field(default_factory=NoiseCfg)
    obs_scales: ObsScalesCfg = field(default_factory=ObsScalesCfg)
    randomization: RandomizationCfg = field(default_factory=RandomizationCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)
    rewards: RewardsCfg = field(default_factory=RewardsCfg)
    init_state: InitStateCfg = field(default_factory=InitStateCfg)

    @property
    def policy_dt_s(self) -> float:
        """Policy time step (s)."""
        return self.sim_dt_s * self.decimation


FRICTION_COMBINES = ("sampled", "average")
"""The values of ``RandomizationCfg.friction_combine``."""


def _check_range(name: str, value: tuple[float, float]) -> None:
    if len(value) != 2 or not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
        raise ConfigError(f"{name} must be a (low, high) pair of finite numbers, got {value!r}")
    if value[0] > value[1]:
        raise ConfigError(f"{name} must have low <= high, got {value!r}")


BYTES_PER_ENV = 125e3
"""Resident memory of one env on the CPU backend (flat ground), as ``benchmarks/env_throughput.py``
measures it (123-125 KB per env at 1024-4096 envs, ``results/env_throughput.json``)."""


def machine_memory_bytes() -> int | None:
    """Physical memory of this machine (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def check_env_memory(num_envs: int, what: str = "env.num_envs") -> None:
    """Refuse an env count whose estimated memory exceeds this machine's.

    Raises:
        ConfigError: naming the count, the estimate and the machine's memory.
    """
    total = machine_memory_bytes()
    need = num_envs * BYTES_PER_ENV
    if total is not None and need > total:
        raise ConfigError(
            f"{what} {num_envs} needs about {need / 2**30:.1f} GiB ({BYTES_PER_ENV / 1e3:.0f} KB per env), "
            f"more than this machine's {total / 2**30:.1f} GiB"
        )


@check_once
def validate_env_cfg(cfg: EnvCfg) -> EnvCfg:
    """Check every value a user can set; raise ``ValueError`` naming the bad one.

    Returns:
        The same config, for chaining.

    """
    from vmts.robots.p1 import ROBOTS

    if not isinstance(cfg.num_envs, int) or cfg.num_envs < 1:
        raise ConfigError(f"env.num_envs must be a positive integer, got {cfg.num_envs!r}")
    check_env_memory(cfg.num_envs)
    if cfg.robot not in ROBOTS:
        raise ConfigError(f"unknown robot {cfg.robot!r}; expected one of {sorted(ROBOTS)}")
    for name in ("episode_length_s", "sim_dt_s", "gait_period_s"):
        v = getattr(cfg, name)
        if not isinstance(v, int | float) or not v > 0:
            raise ConfigError(f"env.{name} must be a positive number, got {v!r}")
    if not isinstance(cfg.decimation, int) or cfg.decimation < 1:
        raise ConfigError(f"env.decimation must be an integer >= 1, got {cfg.decimation!r}")
    if cfg.nthread is not None and (not isinstance(cfg.nthread, int) or cfg.nthread < 1):
        raise ConfigError(f"env.nthread must be None or an integer >= 1, got {cfg.nthread!r}")
    check_height_map_cfg(cfg.height_map)
    if cfg.sim.backend not in SIM_BACKENDS:
        raise ConfigError(f"unknown env.sim.backend {cfg.sim.backend!r}; expected one of {list(SIM_BACKENDS)}")
    for name in ("nconmax", "njmax"):
        v = getattr(cfg.sim, name)
        if not isinstance(v, int) or v < 1:
            raise ConfigError(f"env.sim.{name} must be an integer >= 1, got {v!r}")
    if not isinstance(cfg.sim.graph_capture, bool):
        raise ConfigError(f"env.sim.graph_capture must be true or false, got {cfg.sim.graph_capture!r}")
    c = cfg.commands
    _check_range("commands.lin_vel_x", c.lin_vel_x)
    _check_range("commands.lin_vel_y", c.lin_vel_y)
    _check_range("commands.ang_vel_yaw", c.ang_vel_yaw)
    _check_range("commands.heading_rad", c.heading_rad)
    if not c.heading_stiffness > 0:
        raise ConfigError(f"commands.heading_stiffness must be > 0, got {c.heading_stiffness!r}")
    r = cfg.randomization
    for name in ("payload_mass_kg", "kp_factor", "kd_factor", "friction", "step_delay_s"):
        _check_range(f"randomization.{name}", getattr(r, name))
    for axis, rng in zip("xyz", r.com_shift_m, strict=True):
        _check_range(f"randomization.com_shift_m[{axis}]", rng)
    if not 0.0 <= r.explicit_pd_prob <= 1.0:
        raise ConfigError(f"randomization.explicit_pd_prob must be a probability in [0, 1], got {r.explicit_pd_prob!r}")
    if r.explicit_pd_prob > 0 and cfg.sim.backend != "mujoco_cpu":
        raise ConfigError(
            f"randomization.explicit_pd_prob {r.explicit_pd_prob!r} needs the mujoco_cpu backend (one integrator per "
            f"robot); {cfg.sim.backend!r} steps every world with one (--env.randomization.explicit-pd-prob 0)"
        )
    if r.friction[0] < 0:
        raise ConfigError(f"randomization.friction must be >= 0, got {r.friction!r}")
    if r.friction_combine not in FRICTION_COMBINES:
        raise ConfigError(
            f"randomization.friction_combine must be one of {list(FRICTION_COMBINES)}, got {r.friction_combine!r}"
        )
    if not (isinstance(r.ground_friction, int | float) and math.isfinite(r.ground_friction) and r.ground_friction >= 0):
        raise ConfigError(f"randomization.ground_friction must be a finite number >= 0, got {r.ground_friction!r}")
    if r.step_delay_s[1] >= cfg.sim_dt_s * cfg.decimation:
        raise ConfigError(
            f"randomization.step_delay_s {r.step_delay_s!r} must stay below one policy step "
            f"({cfg.sim_dt_s * cfg.decimation} s)"
        )
    validate_terrain_cfg(cfg.terrain)
    if cfg.terrain_categories not in CATEGORY_MAPS:
        raise ConfigError(
            f"unknown env.terrain_categories {cfg.terrain_categories!r}; expected one of {sorted(CATEGORY_MAPS)}"
        )
    rw = cfg.rewards
    if rw.reward_set not in REWARD_SETS:
        raise ConfigError(f"unknown reward set {rw.reward_set!r}; expected one of {sorted(REWARD_SETS)}")
    for name, weight in rw.weights.items():
        if name not in REWARD_TERMS:
            raise ConfigError(f"unknown reward term {name!r}; expected one of {sorted(REWARD_TERMS)}")
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not math.isfinite(weight):
            raise ConfigError(f"reward weight {name!r} must be a finite number, got {weight!r}")
    return cfg

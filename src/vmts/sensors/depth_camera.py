"""The student's D435i-like depth camera: pose, intrinsics, randomization and the image pipeline.

The camera sits at the P1's D435i mount (base frame (0.11567, 0.0267, -0.09531) m, pitched down
1.0638 rad). Images are **z-depth** (distance along the optical axis, as a real depth camera
reports), made by ray casting each env's terrain mesh with Warp (``MeshRaycaster``).

Default resolution 64 x 40 at 87 deg horizontal FOV, so 61.3 deg vertically: a taller view than the
D435i's own depth stream (87 x 58 deg at 848 x 480), whose rows miss the top and bottom 1.7 deg of it
(``vmts.deploy.depth.resample_depth`` reads them as no return; ``docs/deploy.md``).
The field feeds students small images: extreme-parkour renders 106 x 60 and resizes to 87 x 58;
64 x 40 keeps about half of its pixels, enough to resolve a 0.3 m stair tread at 1.5 m
(about 11 pixels), at half the ray cost, which on a 2-core CPU is what keeps a 256-env
student env above 3k policy steps/s (``benchmarks/depth.py``).

The pipeline of a real student: refresh every ``update_period_steps`` policy steps (5 -> 10 Hz at
50 Hz control), a latency of ``latency_frames`` frames (0 by default: the frame of the refresh step;
1: the frame of the previous refresh, 100 ms older), Gaussian noise, clipping to [near, far] (misses
read as far), and normalisation to [-0.5, 0.5];
optionally what a real D435i adds (``artifacts``: pixels without a return, holes, noise growing with
distance, dropped and blank frames; :mod:`vmts.sensors.depth_artifacts`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from vmts.errors import ConfigError
from vmts.robots.p1 import P1
from vmts.rotations import quat_rotate
from vmts.sensors.depth_artifacts import (
    BlankStretches,
    DepthArtifactsCfg,
    depth_noise_std,
    no_return_mask,
    validate_artifacts,
)
from vmts.sensors.raycaster import MeshRaycaster
from vmts.validation import check_once


@dataclass
class DepthCameraCfg:
    """Depth camera of the student."""

    enabled: bool = False
    """Compute depth images (the ``depth`` and ``proprio_history`` observation groups)."""
    width: int = 64
    """Pixels across."""
    height: int = 40
    """Pixels down."""
    hfov_deg: float = 87.0
    """Horizontal field of view (D435i depth: 87 deg)."""
    near_m: float = 0.0
    """Clip and normalisation range: depth in [near, far] maps to [-0.5, 0.5]."""
    far_m: float = 2.0
    """Far clip (extreme-parkour: 2 m); rays are cast up to ``far_m / cos`` of the corner ray."""
    noise_std_m: float = 0.01
    """Gaussian depth noise (m)."""
    update_period_steps: int = 5
    """Refresh every this many policy steps (5 -> 10 Hz)."""
    latency_frames: int = 0
    """Refresh periods between capture and use (0 or 1). extreme-parkour holds the previous frame (1);
    0 is the default here because it is what a D435i gives: at 60 fps a new frame is ready within
    17 ms of any control step, well inside the 100 ms refresh period. Measured (``docs/students.md``):
    distilled with 0, three seeds of the student cross the 15 cm step under both actuator models (with
    1: two of three), and two of three meet every course goal (with 1: one of three); their protocol
    survival is the same (83% of the teacher's, against 83%). Checkpoints keep the value they were
    trained with."""
    randomize: bool = True
    """Per-env camera randomization (paper Table "Domain Randomization")."""
    pos_range_mm: tuple[float, float] = (5.0, 10.0)
    """Mount offset U(-a, a) along the base x and y axes (mm)."""
    pitch_range_deg: float = 1.0
    """Mount pitch U(-a, a) (deg)."""
    hfov_range_deg: tuple[float, float] = (86.0, 88.0)
    """Horizontal FOV range when randomized."""
    include_legs: bool = True
    """Also cast rays against the robot's thigh and shank capsules, as the real camera sees its legs.
    ``benchmarks/depth.py`` measures the cost on 2 CPU cores: ~13% of the ray throughput, under 1% of
    the student env's steps/s, so it is on by default. The first frame after a reset is terrain only."""
    mount_pos_m: tuple[float, float, float] | None = None
    """Camera position in the base frame; None = the P1's D435i mount."""
    history_length: int = 10
    """Proprioceptive frames in the student's history buffer."""
    frames: int = 1
    """Depth frames in the observation, oldest first (the students: 1; PIE: the last 2)."""
    device: str = ""
    """Ray-casting device; empty = the env's device."""
    artifacts: DepthArtifactsCfg = field(default_factory=DepthArtifactsCfg)
    """What a real D435i adds per frame (all off by default; the student recipe: ``depth_artifacts.D435I``)."""


MAX_FRAMES = 8
"""Most depth frames one observation stacks."""


@check_once
def validate_depth_cfg(cfg: DepthCameraCfg) -> DepthCameraCfg:
    """Check the camera values; raise ``ValueError`` naming the bad one."""
    for name, lo, hi in (("width", 4, 1024), ("height", 4, 1024)):
        v = getattr(cfg, name)
        if not isinstance(v, int) or not lo <= v <= hi:
            raise ConfigError(f"depth camera {name} must be an integer in [{lo}, {hi}], got {v!r}")
    fovs = [cfg.hfov_deg, *(cfg.hfov_range_deg if cfg.randomize else ())]
    for fov in fovs:
        if not 10.0 <= fov <= 170.0:
            raise ConfigError(f"depth camera horizontal FOV must be in [10, 170] deg, got {fov!r}")
    if not 0 <= cfg.near_m < cfg.far_m:
        raise ConfigError(f"depth camera needs 0 <= near_m < far_m, got {cfg.near_m!r}, {cfg.far_m!r}")
    if cfg.update_period_steps < 1:
        raise ConfigError(f"depth camera update_period_steps must be >= 1, got {cfg.update_period_steps!r}")
    if cfg.latency_frames not in (0, 1):
        raise ConfigError(f"depth camera latency_frames must be 0 or 1, got {cfg.latency_frames!r}")
    if cfg.history_length < 1:
        raise ConfigError(f"depth camera history_length must be >= 1, got {cfg.history_length!r}")
    if not isinstance(cfg.frames, int) or not 1 <= cfg.frames <= MAX_FRAMES:
        raise ConfigError(f"depth camera frames must be an integer in [1, {MAX_FRAMES}], got {cfg.frames!r}")
    validate_artifacts(cfg.artifacts)
    if cfg.mount_pos_m is not None:
        lo, hi = BASE_BOX_M
        if all(a < x < b for a, x, b in zip(lo, cfg.mount_pos_m, hi, strict=True)):
            raise ConfigError(
                f"depth camera mount_pos_m {cfg.mount_pos_m!r} lies inside the robot's base "
                f"(box {lo} .. {hi} m in the base frame): every pixel would read ~0 m"
            )
    return cfg


BASE_BOX_M = ((-0.115, -0.13, 0.01), (0.135, 0.13, 0.19))
"""The P1 base's collision box in the base frame (p1.xml), lower and upper corners."""

BLIND_FRACTION = 0.95
"""A camera whose first frame has this fraction of pixels closer than 5 cm is reported as blocked."""


def focal_from_hfov(width: int, hfov_deg: float) -> float:
    """Focal length in pixels of a pinhole with this horizontal FOV (pixel centres span the FOV)."""
    return 0.5 * width / math.tan(math.radians(hfov_deg) / 2)


def pitch_matrix(pitch_rad: torch.Tensor) -> torch.Tensor:
    """[N, 3, 3] rotations about y; positive pitch turns the x axis downwards."""
    c, s = torch.cos(pitch_rad), torch.sin(pitch_rad)
    z, o = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([torch.stack([c, z, s], -1), torch.stack([z, o, z], -1), torch.stack([-s, z, c], -1)], -2)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """[N, 3, 3] rotation matrices of (w, x, y, z) quaternions."""
    eye = torch.eye(3, device=q.device).expand(q.shape[0], 3, 3)
    return torch.stack([quat_rotate(q, eye[:, :, i]) for i in range(3)], dim=-1)


class DepthCamera:
    """Per-env cameras, their randomization and the image pipeline.

    Args:
        cfg: Camera configuration.
        raycaster: Ray caster over the terrain meshes.
        num_envs: Number of envs.
        device: Device of the output images.
        generator: RNG of randomization and noise.
    """

    def __init__(
        self,
        cfg: DepthCameraCfg,
        raycaster: MeshRaycaster,
        num_envs: int,
        device: torch.device,
        generator: torch.Generator,
        leg_shape: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> None:
        self.cfg = validate_depth_cfg(cfg)
        self.raycaster = raycaster
        self.device = device
        self.generator = generator
        self.leg_shape = leg_shape
        """Half-lengths [C] and radii [C] (m) of the leg capsules, used when ``include_legs``."""
        self.flat_ground: Callable[[torch.Tensor, torch.Tensor | None], torch.Tensor] | None = None
        """Ablation (``vmts eval --depth flat``): (base positions [K, 3], env ids or None) -> [K] ground
        heights (m); when set, every frame shows the horizontal plane at that height instead of the
        terrain: the image the camera would give on flat ground, from the same pose, legs included."""
        n = num_envs
        self.nominal_pos_b = torch.tensor(cfg.mount_pos_m or P1.camera_pos_m, device=device)
        self.mount_pos_b = self.nominal_pos_b.repeat(n, 1)
        self.mount_pitch = torch.full((n,), P1.camera_pitch_rad, device=device)
        self.focal_px = torch.full((n,), focal_from_hfov(cfg.width, cfg.hfov_deg), device=device)
        corner = math.hypot(1.0, math.hypot(0.5 * cfg.width, 0.5 * cfg.height) / min(self.focal_px).item())
        self.max_range_m = cfg.far_m * corner * 1.1
        shape = (n, cfg.height, cfg.width)
        self.latest = torch.full(shape, cfg.far_m, device=device)
        """[N, H, W] last captured z-depth (m), before noise."""
        self.output = torch.full(shape, cfg.far_m, device=device)
        """[N, H, W] z-depth (m) the policy sees now (after latency), before noise."""
        self.blank = BlankStretches(cfg.artifacts, n, device, generator)
        """The stretches of blank frames under way (artifacts ``blank_frame_prob``)."""
        no_blank = torch.zeros(n, dtype=torch.bool, device=device)
        self.image = self._to_image(self.output, no_blank).repeat(1, cfg.frames, 1, 1)
        """[N, F, H, W] the policy's last F images (newest last): noisy, clipped, normalised (:meth:`observation`)."""
        self.randomize(torch.arange(n, device=device))

    def randomize(self, env_ids: torch.Tensor) -> None:
        """Draw mount offset, pitch and FOV of some envs (nominal ones with randomization off)."""
        c, k, g, dev = self.cfg, len(env_ids), self.generator, self.device
        nominal = self.nominal_pos_b
        if not c.randomize:
            self.mount_pos_b[env_ids] = nominal
            self.mount_pitch[env_ids] = P1.camera_pitch_rad
            self.focal_px[env_ids] = focal_from_hfov(c.width, c.hfov_deg)
            return

        def u(*shape: int) -> torch.Tensor:
            return torch.rand(*shape, generator=g, device=dev) * 2 - 1

        offset = torch.zeros(k, 3, device=dev)
        offset[:, 0] = u(k) * c.pos_range_mm[0] * 1e-3
        offset[:, 1] = u(k) * c.pos_range_mm[1] * 1e-3
        self.mount_pos_b[env_ids] = nominal + offset
        self.mount_pitch[env_ids] = P1.camera_pitch_rad + u(k) * math.radians(c.pitch_range_deg)
        lo, hi = c.hfov_range_deg
        fov = lo + (u(k) + 1) * 0.5 * (hi - lo)
        self.focal_px[env_ids] = 0.5 * c.width / torch.tan(torch.deg2rad(fov) / 2)

    def pose(
        self, base_pos_w: torch.Tensor, base_quat_w: torch.Tensor, env_ids: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Camera positions [K, 3] and camera-to-world rotations [K, 3, 3] of envs ``env_ids`` (default all)."""
        ids = slice(None) if env_ids is None else env_ids
        pos = base_pos_w + quat_rotate(base_quat_w, self.mount_pos_b[ids])
        rot = quat_to_matrix(base_quat_w) @ pitch_matrix(self.mount_pitch[ids])
        return pos, rot

    def capture(
        self,
        env_mesh: torch.Tensor,
        base_pos_w: torch.Tensor,
        base_quat_w: torch.Tensor,
        env_ids: torch.Tensor | None = None,
        legs_w: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> torch.Tensor:
        """[K, H, W] raw z-depth (m) of the cameras of envs ``env_ids`` (default all); misses read as ``far_m``.

        Args:
            env_mesh: [K] mesh index of each env; base_pos_w, base_quat_w: [K, 3], [K, 4] base poses.
            legs_w: leg capsule centres and axes [K, C, 3] each; seen when ``include_legs``.
        """
        ids = slice(None) if env_ids is None else env_ids
        pos, rot = self.pose(base_pos_w, base_quat_w, env_ids)
        legs = None
        if self.cfg.include_legs and legs_w is not None and self.leg_shape is not None:
            legs = (legs_w[0], legs_w[1], *self.leg_shape)
        plane = None if self.flat_ground is None else self.flat_ground(base_pos_w, env_ids)
        d = self.raycaster.render(
            env_mesh, pos, rot, self.focal_px[ids], self.cfg.width, self.cfg.height, self.max_range_m, legs, plane
        ).to(self.device)
        return torch.where(d < 0, torch.full_like(d, self.cfg.far_m), d)

    def step(
        self,
        step_count: torch.Tensor,
        env_mesh: torch.Tensor,
        base_pos_w: torch.Tensor,
        base_quat_w: torch.Tensor,
        legs_w: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> None:
        """Refresh the envs whose step count is a multiple of the period (with the configured latency).

        Args:
            step_count: [N] policy steps since each env's reset.
            legs_w: [N, C, 3] leg capsule centres and axes.
        """
        due = (step_count % self.cfg.update_period_steps) == 0
        ids = due.nonzero(as_tuple=False).flatten()
        if len(ids) == 0:
            return
        if self.cfg.latency_frames == 1:
            self.output[ids] = self.latest[ids]
        legs = None if legs_w is None else (legs_w[0][ids], legs_w[1][ids])
        frame = self.capture(env_mesh[ids], base_pos_w[ids], base_quat_w[ids], ids, legs)
        self.latest[ids] = frame
        if self.cfg.latency_frames == 0:
            self.output[ids] = frame
        p_drop = self.cfg.artifacts.dropped_frame_prob
        if p_drop > 0:  # a late or lost frame: the policy keeps the image it had
            ids = ids[torch.rand(len(ids), generator=self.generator, device=self.device) >= p_drop]
        image = self._to_image(self.output[ids], self.blank.advance(ids))
        self.image[ids] = torch.cat([self.image[ids, 1:], image], dim=1)

    def reset(
        self,
        env_ids: torch.Tensor,
        env_mesh: torch.Tensor,
        base_pos_w: torch.Tensor,
        base_quat_w: torch.Tensor,
    ) -> None:
        """Re-randomize some cameras and fill their buffers with a fresh frame."""
        self.randomize(env_ids)
        self.refresh(env_ids, env_mesh, base_pos_w, base_quat_w)

    def refresh(
        self,
        env_ids: torch.Tensor,
        env_mesh: torch.Tensor,
        base_pos_w: torch.Tensor,
        base_quat_w: torch.Tensor,
    ) -> None:
        """Fill some cameras' buffers (every frame of the stack) with a fresh frame, as after a reset."""
        frame = self.capture(env_mesh, base_pos_w, base_quat_w, env_ids)
        blocked = (frame < 0.05).float().mean(dim=(1, 2)) > BLIND_FRACTION
        if blocked.any():
            warnings.warn(
                f"depth camera of env(s) {env_ids[blocked].tolist()[:8]} sees {BLIND_FRACTION:.0%}+ of its pixels "
                f"at ~0 m: the camera (mount {tuple(self.nominal_pos_b.tolist())} m) is inside a body or the ground",
                RuntimeWarning,
                stacklevel=2,
            )
        self.latest[env_ids] = frame
        self.output[env_ids] = frame
        self.blank.reset(env_ids)
        self.image[env_ids] = self._to_image(frame, self.blank.advance(env_ids)).expand(-1, self.cfg.frames, -1, -1)

    def observation(self) -> torch.Tensor:
        """[N, F, H, W] the policy's last F images, newest last: noisy, clipped, normalised to [-0.5, 0.5].

        Depth in [near, far] maps to [-0.5, 0.5]. A just-reset env repeats its first frame F times.
        The noise is drawn once per frame (when a frame reaches the policy), not per policy step:
        between two refreshes a real camera's driver hands the same image again, and a held image
        lets the student encode each frame once (:class:`~vmts.policies.student.DepthStudent`).
        """
        return self.image.clone()

    def _to_image(self, depth_m: torch.Tensor, blank: torch.Tensor | None = None) -> torch.Tensor:
        """[K, H, W] z-depth (m) -> [K, 1, H, W] noisy, clipped to [near, far], normalised to [-0.5, 0.5].

        ``blank``: [K] bool, frames without any return (a blank stretch); None: none.
        """
        c, a = self.cfg, self.cfg.artifacts
        d = depth_m
        if c.noise_std_m > 0 or a.noise_std_per_m2 > 0:
            std = depth_noise_std(depth_m, c.noise_std_m, a)
            d = d + torch.randn(d.shape, generator=self.generator, device=d.device) * std
        d = torch.clamp(d, c.near_m, c.far_m)
        if a.enabled:  # pixels without a return read as far, as on the robot
            d = torch.where(no_return_mask(depth_m, a, self.generator, blank), c.far_m, d)
        return ((d - c.near_m) / (c.far_m - c.near_m) - 0.5).unsqueeze(1)

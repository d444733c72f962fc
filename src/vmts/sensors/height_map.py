"""The teacher's privileged height map: ground heights on a yaw-aligned grid around the base.

As the field does (legged_gym, LimX point-foot critic), the heights are read from the terrain
description directly rather than ray cast, and each value is
``clip(base_z - offset - h, -clip, clip) * scale``: positive where the ground is below the usual
standing height.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from vmts.errors import ConfigError
from vmts.rotations import yaw_from_quat


@dataclass
class HeightMapCfg:
    """Height-map layout (default: 11 x 11 points at 0.1 m, "within 1 m" of the base)."""

    size_x: int = 11
    """Points along the base's heading."""
    size_y: int = 11
    """Points across."""
    resolution_m: float = 0.1
    """Spacing of the points."""
    offset_m: float = 0.5
    """Subtracted from base_z - h (LimX: 0.5 m)."""
    clip_m: float = 1.0
    """Clip of base_z - offset - h."""
    scale: float = 5.0
    """Multiplier after clipping."""
    noise_m: float = 0.0
    """Half-width of a uniform noise on every height of the actor's map, drawn anew each step (m;
    legged_gym: 0.1). The critic reads the map without it. 0 = none."""
    shift_m: float = 0.0
    """Half-width of a uniform offset of the actor's whole grid, in x and in y of the yaw frame (m),
    drawn per robot at each reset and held for the episode: the map is read where the robot wrongly
    believes the ground to be, as the scan-offset noise of Miki et al. (2022) models a map's
    misregistration, so that a teacher cannot place its feet to the centimetre a student cannot
    know. The critic reads the true grid. 0 = none."""


def check_height_map_cfg(cfg: HeightMapCfg) -> HeightMapCfg:
    """``cfg`` if its layout and noise are valid; otherwise a ``ConfigError`` naming the bad value."""
    if cfg.size_x < 1 or cfg.size_y < 1 or not cfg.resolution_m > 0:
        raise ConfigError(
            f"height map needs size_x, size_y >= 1 and resolution_m > 0, "
            f"got {cfg.size_x}, {cfg.size_y}, {cfg.resolution_m}"
        )
    for name in ("noise_m", "shift_m"):
        value = getattr(cfg, name)
        if not value >= 0:  # also refuses NaN
            raise ConfigError(f"env.height_map.{name} must be a half-width >= 0 m, got {value}")
    return cfg


def grid_points(cfg: HeightMapCfg, device: torch.device | str = "cpu") -> torch.Tensor:
    """[P, 3] point offsets in the yaw frame (x forward, y left), x-major, z = 0.

    Point k is (x_i, y_j) with k = i * size_y + j, x_i and y_j centred on the base.
    """
    check_height_map_cfg(cfg)
    xs = (torch.arange(cfg.size_x, device=device) - (cfg.size_x - 1) / 2) * cfg.resolution_m
    ys = (torch.arange(cfg.size_y, device=device) - (cfg.size_y - 1) / 2) * cfg.resolution_m
    gx, gy = torch.meshgrid(xs, ys, indexing="ij")
    return torch.stack([gx.flatten(), gy.flatten(), torch.zeros(gx.numel(), device=device)], dim=1)


def scan_points_w(base_pos_w: torch.Tensor, base_quat_w: torch.Tensor, points_b: torch.Tensor) -> torch.Tensor:
    """[N, P, 2] world xy of the grid points of every robot (the grid turned by the base's yaw only).

    Args:
        base_pos_w: [N, 3] base positions (m).
        base_quat_w: [N, 4] base orientations (w, x, y, z).
        points_b: [P, 2 or 3] grid offsets from ``grid_points``, or [N, P, 2 or 3] a grid per robot
            (the shifted grids of ``HeightMapCfg.shift_m``), in the yaw frame (m).
    """
    yaw = yaw_from_quat(base_quat_w)[:, None, None]
    pts = points_b[..., :2]
    perp = torch.stack([-pts[..., 1], pts[..., 0]], dim=-1)  # the points turned by +90 deg
    return torch.addcmul(base_pos_w[:, None, :2], torch.cos(yaw), pts).addcmul_(torch.sin(yaw), perp)


def height_map_from_ground(
    cfg: HeightMapCfg,
    base_z_m: torch.Tensor,
    ground_m: torch.Tensor,
    generator: torch.Generator | None = None,
    noisy: bool = True,
) -> torch.Tensor:
    """[N, P] the observation from [N] base heights and [N, P] ground heights under the grid (m).

    ``noisy`` adds ``cfg.noise_m`` (the actor's map); ``noisy=False`` gives the critic's.
    """
    h = ground_m
    if noisy and cfg.noise_m > 0:
        h = h + (torch.rand(h.shape, generator=generator, device=h.device) * 2 - 1) * cfg.noise_m
    rel = base_z_m[:, None] - cfg.offset_m - h
    return torch.clamp(rel, -cfg.clip_m, cfg.clip_m) * cfg.scale


def height_map(
    cfg: HeightMapCfg,
    base_pos_w: torch.Tensor,
    base_quat_w: torch.Tensor,
    height_fn: Callable[[torch.Tensor], torch.Tensor],
    points_b: torch.Tensor,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """[N, P] the height-map observation.

    Args:
        cfg: Layout and transform.
        base_pos_w: [N, 3] base positions.
        base_quat_w: [N, 4] base orientations; only their yaw rotates the grid.
        height_fn: [N, P, 2] world points -> [N, P] ground heights.
        points_b: [P, 3] grid offsets from ``grid_points``.
        generator: RNG of the optional noise.

    """
    ground = height_fn(scan_points_w(base_pos_w, base_quat_w, points_b))
    return height_map_from_ground(cfg, base_pos_w[:, 2], ground, generator)


FOOTHOLD_X_M: tuple[float, float] = (-0.1, 0.3)
"""Where the next footholds lie along the heading (m, yaw frame): from just behind the base to the
ground a point foot reaches within a step or two at walking speed."""
FOOTHOLD_HALF_WIDTH_M: float = 0.1
"""Half-width of the foothold strip across the heading (m): on the default 0.1 m grid its three
middle columns."""


def foothold_edge_m(
    cfg: HeightMapCfg,
    map_values: torch.Tensor,
    x_range_m: tuple[float, float] = FOOTHOLD_X_M,
    half_width_m: float = FOOTHOLD_HALF_WIDTH_M,
) -> torch.Tensor:
    """[N] the largest break of the ground along the heading in the foothold strip (m).

    The break at a grid point is the second difference of the ground heights along x,
    |h(x + r) - 2 h(x) + h(x - r)| with r the grid spacing: 0 on a plane and on any constant slope,
    the riser's height at the points beside a step's edge, r tan(theta) at the foot of a ramp of
    angle theta. Points whose x lies in ``x_range_m`` and |y| <= ``half_width_m`` are scored;
    their neighbours along x may lie outside it, never outside the grid.

    Args:
        cfg: The map's layout and transform (``map_values`` = clip(base_z - offset - h) x scale).
        map_values: [N, P] maps on the true grid without noise (the critic's ``height_map``), x-major.
        x_range_m: [min, max] x of the scored points (m).
        half_width_m: The strip's half-width across the heading (m).

    Raises:
        ConfigError: the map's width is not ``size_x x size_y``, or no grid point with neighbours on
            both sides along x lies in the strip.
    """
    nx, ny = cfg.size_x, cfg.size_y
    if map_values.shape[-1] != nx * ny:
        raise ConfigError(f"a height map of {nx} x {ny} points has {nx * ny} values, got {map_values.shape[-1]}")
    grid = grid_points(cfg).view(nx, ny, 3)
    xs, ys = grid[:, 0, 0].tolist(), grid[0, :, 1].tolist()
    eps = 1e-6 * cfg.resolution_m
    rows = [i for i in range(1, nx - 1) if x_range_m[0] - eps <= xs[i] <= x_range_m[1] + eps]
    cols = [j for j in range(ny) if abs(ys[j]) <= half_width_m + eps]
    if not rows or not cols:
        raise ConfigError(
            f"the foothold strip x in {list(x_range_m)} m, |y| <= {half_width_m} m holds no point of the "
            f"{nx} x {ny} map at {cfg.resolution_m} m with neighbours on both sides along x"
        )
    v = map_values.reshape(*map_values.shape[:-1], nx, ny)[..., rows[0] - 1 : rows[-1] + 2, cols[0] : cols[-1] + 1]
    second = v[..., 2:, :] - 2 * v[..., 1:-1, :] + v[..., :-2, :]  # of base_z - offset - h, x scale
    return second.abs().flatten(-2).amax(dim=-1) / cfg.scale

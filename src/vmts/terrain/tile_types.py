"""The tile types of the terrain grid: one config class per type, with its generator and its checks.

As in mjlab's sub-terrains (and legged_gym's terrain functions), a type is a dataclass of its own
parameters whose :meth:`TileTypeCfg.make` builds one tile at difficulty d in [0, 1] (its row of the
grid). :class:`TileTypesCfg` holds one instance per type, and its field order is the order of
``TERRAIN_TYPES`` (the index the observations, the curriculum and the gate use). Adding a type is a
class here and a field of :class:`TileTypesCfg`; its share of the grid's columns is set in
``TerrainCfg.proportions`` and its category for the teacher's gate by the class's ``paper_category``.

"up"/"down" are seen from the spawn point at the tile centre: on ``slope_up`` / ``stairs_up`` the
ground rises as the robot walks out (the centre is a pit), on ``slope_down`` / ``stairs_down`` it
falls (the centre is a hill or pyramid).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from vmts.errors import ConfigError
from vmts.terrain.tile import COARSE_RES_M, Tile, grid, hfield_tile, ring, side_of

if TYPE_CHECKING:
    from vmts.terrain.config import TerrainCfg

PAPER_CATEGORIES: tuple[str, ...] = ("plane", "slope", "rough", "stairs")
"""The paper's 4 terrain categories, in the order of the gate's one-hot input."""

EDGE_MARGIN_M = 0.5
"""Flat margin (m) inside a tile's edge: slopes end there, rough noise fades out over it, boxes stay inside it."""


@dataclass
class TileTypeCfg:
    """A tile type: its parameters (the fields of a subclass) and how to build one tile of it."""

    paper_category: ClassVar[str] = "plane"
    """The type's category among ``PAPER_CATEGORIES`` (``env.terrain_categories = "paper"``)."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """One tile at difficulty ``d`` in [0, 1], in the tile's frame (``world`` gives its size and grids)."""
        raise NotImplementedError

    def check(self, world: TerrainCfg, name: str) -> None:
        """Refuse parameters this type cannot build in ``world`` (``name``: its field in ``TileTypesCfg``).

        Raises:
            ConfigError: naming the parameter as ``terrain.types.<name>.<field>``, its value and what was expected.
        """
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"terrain.types.{name}.{f.name} must be a number >= 0, got {v!r}")


def _flat_tile(boxes: np.ndarray, world: TerrainCfg, floor_m: float = 0.0, **kw) -> Tile:
    """A piecewise-flat tile: a floor plane at ``floor_m`` raised by ``boxes``."""
    x, _ = grid(world.tile_size_m, world.horizontal_res_m)
    return Tile(np.full_like(x, floor_m), boxes, "box", floor_m=floor_m, **kw)


@dataclass
class PlaneCfg(TileTypeCfg):
    """Flat ground: the same tile on every row (the curriculum's own test of a walker)."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """A floor plane at z = 0."""
        return _flat_tile(np.zeros((0, 6)), world)


@dataclass
class SlopeCfg(TileTypeCfg):
    """A pyramid slope of rise/run ``max_slope * d`` from the central platform out to the edge margin."""

    paper_category: ClassVar[str] = "slope"
    up: ClassVar[bool] = True
    """Up: the centre is a pit and the ground rises outwards; down: the centre is a hill."""
    max_slope: float = 0.6
    """Rise/run at d = 1 (0.6: 31 deg)."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """On MuJoCo's coarse heightfield (the slope's faces are planar, so 0.5 m vertices are exact)."""
        x, y = grid(world.tile_size_m, world.horizontal_res_m)
        cx, cy = grid(world.tile_size_m, COARSE_RES_M)
        outer = world.tile_size_m / 2 - EDGE_MARGIN_M
        ring_dist = np.clip(np.maximum(np.abs(cx), np.abs(cy)), world.platform_half_m, outer)
        rise = self.max_slope * d * (outer - ring_dist)
        heights = -rise if self.up else rise
        return hfield_tile(heights, world.tile_size_m, x, y, "coarse", "frame" if self.up else "floor")


@dataclass
class SlopeUpCfg(SlopeCfg):
    """``slope_up``: walking out of the centre climbs."""

    up: ClassVar[bool] = True


@dataclass
class SlopeDownCfg(SlopeCfg):
    """``slope_down``: walking out of the centre descends."""

    up: ClassVar[bool] = False


@dataclass
class RoughCfg(TileTypeCfg):
    """Uniform height noise +-(``min_m`` + (``max_m`` - ``min_m``) d) on a ``res_m`` vertex grid.

    legged_gym draws its noise on a 0.2 m grid and interpolates it linearly, as MuJoCo's heightfield
    does here; the noise fades out over the edge margin.
    """

    paper_category: ClassVar[str] = "rough"
    min_m: float = 0.02
    """Noise amplitude at d = 0."""
    max_m: float = 0.10
    """Noise amplitude at d = 1."""
    res_m: float = 0.2
    """Vertex spacing of the noise (a multiple of ``horizontal_res_m`` that divides the tile)."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """On a ``res_m`` heightfield; draws the noise from ``rng``."""
        x, y = grid(world.tile_size_m, world.horizontal_res_m)
        half = world.tile_size_m / 2
        amp = self.min_m + (self.max_m - self.min_m) * d
        rx, ry = grid(world.tile_size_m, self.res_m)
        fade = np.clip((half - np.maximum(np.abs(rx), np.abs(ry))) / EDGE_MARGIN_M, 0.0, 1.0)
        noise = rng.uniform(-amp, amp, size=rx.shape) * fade
        return hfield_tile(noise, world.tile_size_m, x, y, "fine", "frame")

    def check(self, world: TerrainCfg, name: str) -> None:
        """Amplitudes and a noise grid on the query grid."""
        super().check(world, name)
        if self.min_m > self.max_m:
            raise ConfigError(f"terrain.types.{name}.min_m {self.min_m} must be <= max_m {self.max_m}")
        res = world.horizontal_res_m
        cells, rough = world.tile_size_m / res, self.res_m / res
        if (
            not rough >= 1 - 1e-6
            or abs(rough - round(rough)) > 1e-6
            or abs(cells / rough - round(cells / rough)) > 1e-6
        ):
            raise ConfigError(
                f"terrain.types.{name}.res_m {self.res_m!r} must be a multiple of horizontal_res_m {res!r} "
                f"that divides tile_size_m {world.tile_size_m!r}"
            )


@dataclass
class StairsCfg(TileTypeCfg):
    """Concentric square steps of ``step_width_m`` and height ``step_min_m`` + (``step_max_m`` - ``step_min_m``) d.

    The steps are boxes, so that risers are vertical; they run from the platform to the edge margin.
    """

    paper_category: ClassVar[str] = "stairs"
    up: ClassVar[bool] = True
    """Up: a pit whose rings rise outwards to z = 0; down: a stepped pyramid."""
    step_min_m: float = 0.05
    """Step height at d = 0."""
    step_max_m: float = 0.18
    """Step height at d = 1."""
    step_width_m: float = 0.30
    """Tread depth (legged_gym: 0.31 m, here on the 0.05 m box grid)."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """A floor plane with the steps as boxes; an up staircase's rings are grouped by side of the tile."""
        h = self.step_min_m + (self.step_max_m - self.step_min_m) * d
        w, p, half = self.step_width_m, world.platform_half_m, world.tile_size_m / 2
        n = int((half - EDGE_MARGIN_M - p) // w)
        boxes: list[list[float]] = []
        if self.up:
            floor = -n * h
            for j in range(1, n + 1):  # ring j: between squares p + (j-1) w and p + j w (last: tile edge)
                inner = p + (j - 1) * w
                outer = half if j == n else p + j * w
                boxes += ring(inner, outer, top=floor + j * h, bottom=floor - 0.1)
            groups = np.arange(len(boxes)) % 4  # the side of each ring's box (see ring)
            return _flat_tile(np.array(boxes), world, floor, box_groups=groups, surround="frame")
        for j in range(1, n + 1):  # slab j: square p + (n - j) w, top j h, stacked
            a = p + (n - j) * w
            boxes.append([0.0, 0.0, 0.5 * (j * h - 0.1), a, a, 0.5 * (j * h + 0.1)])
        return _flat_tile(np.array(boxes), world)

    def check(self, world: TerrainCfg, name: str) -> None:
        """Step sizes, and a tile that holds the platform, two steps and the edge margin per side."""
        super().check(world, name)
        if self.step_min_m > self.step_max_m:
            raise ConfigError(
                f"terrain.types.{name}.step_min_m {self.step_min_m} must be <= step_max_m {self.step_max_m}"
            )
        if not self.step_width_m > 0:
            raise ConfigError(f"terrain.types.{name}.step_width_m must be > 0, got {self.step_width_m!r}")
        min_tile = 2 * (world.platform_half_m + 2 * self.step_width_m + EDGE_MARGIN_M)
        if world.tile_size_m < min_tile:
            raise ConfigError(
                f"terrain.tile_size_m {world.tile_size_m} is too small for a staircase: it needs >= {min_tile} m "
                f"(platform {2 * world.platform_half_m} m, two {self.step_width_m} m steps and a "
                f"{EDGE_MARGIN_M} m rim per side)"
            )


@dataclass
class StairsUpCfg(StairsCfg):
    """``stairs_up``: walking out of the centre climbs the steps."""

    up: ClassVar[bool] = True


@dataclass
class StairsDownCfg(StairsCfg):
    """``stairs_down``: walking out of the centre descends them."""

    up: ClassVar[bool] = False


@dataclass
class ObstaclesCfg(TileTypeCfg):
    """``count`` boxes of height (0.5..1) x (0.05 + (``max_m`` - 0.05) d) m and 0.4-1.0 m sides.

    They lie outside the central platform, spread evenly over the tile's four sides. The paper's
    categories read them as "stairs": like stairs they are box edges that the feet must clear.
    """

    paper_category: ClassVar[str] = "stairs"
    count: int = 20
    """Boxes per tile."""
    max_m: float = 0.20
    """Obstacle height at d = 1."""

    def make(self, world: TerrainCfg, d: float, rng: np.random.Generator) -> Tile:
        """Boxes on the box grid drawn from ``rng``, grouped by the side of the tile (+y, -y, +x, -x)."""
        res, half, p = world.box_res_m, world.tile_size_m / 2, world.platform_half_m
        top = 0.05 + (self.max_m - 0.05) * d
        boxes, sides = [], []
        for k in range(self.count):
            side = k % 4
            while True:
                hx, hy = (rng.integers(4, 11, size=2) * res).tolist()  # half sizes 0.2 .. 0.5 m
                reach = half - EDGE_MARGIN_M - np.array([hx, hy])  # boxes stay inside the edge margin
                cx, cy = (np.round(rng.uniform(-reach, reach) / res) * res).tolist()
                if (abs(cx) >= p + hx or abs(cy) >= p + hy) and side_of(cx, cy) == side:
                    break
            hz = 0.5 * (rng.uniform(0.5, 1.0) * top + 0.1)
            boxes.append([cx, cy, hz - 0.1, hx, hy, hz])
            sides.append(side)
        return _flat_tile(np.array(boxes).reshape(-1, 6), world, box_groups=np.array(sides, dtype=int))

    def check(self, world: TerrainCfg, name: str) -> None:
        """A whole number of boxes, at least one."""
        super().check(world, name)
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise ConfigError(f"terrain.types.{name}.count must be an integer >= 1, got {self.count!r}")


@dataclass
class TileTypesCfg:
    """The parameters of every tile type; the field order is ``TERRAIN_TYPES``."""

    plane: PlaneCfg = field(default_factory=PlaneCfg)
    slope_up: SlopeUpCfg = field(default_factory=SlopeUpCfg)
    slope_down: SlopeDownCfg = field(default_factory=SlopeDownCfg)
    rough: RoughCfg = field(default_factory=RoughCfg)
    stairs_up: StairsUpCfg = field(default_factory=StairsUpCfg)
    stairs_down: StairsDownCfg = field(default_factory=StairsDownCfg)
    obstacles: ObstaclesCfg = field(default_factory=ObstaclesCfg)

    def of(self, name: str) -> TileTypeCfg:
        """The config of type ``name``."""
        return getattr(self, name)


TERRAIN_TYPES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TileTypesCfg))
"""Known tile types, in index order (the fields of :class:`TileTypesCfg`)."""

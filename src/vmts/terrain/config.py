"""Configuration of the terrain curriculum (Rudin et al. 2022, legged_gym; LimX point-foot configs)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vmts.errors import ConfigError
from vmts.terrain.tile_types import TERRAIN_TYPES, TileTypesCfg
from vmts.validation import check_once

INIT_LEVELS = ("random", "even")
"""How robots are first placed on the rows (``TerrainCfg.init_levels``)."""

DEFAULT_SHARES: dict[str, float] = {
    "plane": 0.1,
    "slope_up": 0.1,
    "slope_down": 0.1,
    "rough": 0.15,
    "stairs_up": 0.2,
    "stairs_down": 0.2,
    "obstacles": 0.15,
}
"""Default share of the grid's columns per type; a type not named here has none until one is set."""


def _default_proportions() -> dict[str, float]:
    """Every type's default share, so that each has its own option (``--env.terrain.proportions.rough``)."""
    return {t: DEFAULT_SHARES.get(t, 0.0) for t in TERRAIN_TYPES}


@dataclass
class TerrainCfg:
    """The world: a grid of tiles, rows = difficulty levels, columns = types by proportion.

    Difficulty of row r is d = r / (num_levels - 1) in [0, 1] (d = 0 for a single level), so the
    top row reaches each type's maxima, or ``difficulties[r]`` where those are given. What a type
    builds at d, and its parameters, are its config in ``types`` (``vmts.terrain.tile_types``):
    slopes up to 31 deg, rough ground of +-2-10 cm, stairs of 5-18 cm steps, obstacles up to 20 cm.
    """

    kind: str = "flat"
    """"flat" (a plane, no curriculum) or "curriculum" (the tile grid below)."""
    num_levels: int = 10
    """Rows of the grid (difficulty levels)."""
    num_cols: int = 20
    """Columns of the grid, assigned to types by ``proportions``."""
    tile_size_m: float = 8.0
    """Side of a square tile."""
    proportions: dict[str, float] = field(default_factory=_default_proportions)
    """Share of columns per type (normalised by their sum)."""
    seed: int = 0
    """Seed of the generator (independent of the env seed)."""
    horizontal_res_m: float = 0.1
    """Vertex spacing of the height-query grid (every ground is exact on it)."""
    box_res_m: float = 0.05
    """Grid on which box edges are placed (stairs and obstacles)."""
    platform_half_m: float = 1.0
    """Half side of the flat central platform where robots spawn."""
    types: TileTypesCfg = field(default_factory=TileTypesCfg)
    """Each tile type's parameters (``--env.terrain.types.stairs-up.step-max-m 0.2``)."""
    curriculum: bool = True
    """Move robots between levels at reset (``vmts.terrain.curriculum``: promote a robot that lived its
    episode, left the tile's centre and tracked its commands; demote one credited < half its command)."""
    promote_distance_m: float | None = None
    """Distance (m) a robot must end from its spawn, and be credited along its commands, to be
    promoted; None = out of the flat centre, twice ``platform_half_m`` (legged_gym: half a tile,
    which the paper's commands rarely carry a robot; see ``analysis/curriculum_rule.py``)."""
    promote_tracking: float = 0.5
    """Share of its commanded distance a robot must be credited along the commands to be promoted
    (one half, the field's demotion line: ``vmts.terrain.curriculum``)."""

    @property
    def promote_threshold_m(self) -> float:
        """The promotion distance: ``promote_distance_m``, or twice the platform's half-width."""
        return 2.0 * self.platform_half_m if self.promote_distance_m is None else self.promote_distance_m

    max_init_level: int | None = None
    """Initial levels are drawn from 0 .. max_init_level; None = min(5, num_levels - 1) (legged_gym
    starts robots on the lower 6 of its 10 rows)."""

    init_levels: str = "random"
    """How robots are first placed on rows 0 .. ``init_level_cap``: ``random`` (each row drawn
    uniformly, legged_gym) or ``even`` (each type's robots dealt out over the rows in turn: counts
    per row differ by at most one, for runs whose robots stay on their rows)."""

    @property
    def init_level_cap(self) -> int:
        """The highest initial level: ``max_init_level``, or its default."""
        return min(5, self.num_levels - 1) if self.max_init_level is None else self.max_init_level

    difficulties: tuple[float, ...] = ()
    """Difficulty d of each row, one per level (empty: r / (num_levels - 1)); the evaluation worlds
    of ``vmts eval --protocol paper`` build just the rows they use this way."""

    def difficulty(self, level: int) -> float:
        """D of a row."""
        if self.difficulties:
            return float(self.difficulties[level])
        return 0.0 if self.num_levels == 1 else level / (self.num_levels - 1)


MAX_TILES = 2000
"""Most tiles (num_levels x num_cols) a world may have: 10 x the default 10 x 20 grid. Each tile is
a MuJoCo model and a height grid; the bound keeps a typo (``num_levels 1000000``) from building
for minutes instead of failing at once."""


@check_once
def validate_terrain_cfg(cfg: TerrainCfg) -> TerrainCfg:
    """Check the terrain values; raise ``ValueError`` naming the bad one."""
    if cfg.kind not in ("flat", "curriculum"):
        raise ConfigError(f"unknown terrain kind {cfg.kind!r}; expected 'flat' or 'curriculum'")
    if not isinstance(cfg.num_levels, int) or cfg.num_levels < 1:
        raise ConfigError(f"terrain.num_levels must be an integer >= 1, got {cfg.num_levels!r}")
    if not isinstance(cfg.num_cols, int) or cfg.num_cols < 1:
        raise ConfigError(f"terrain.num_cols must be an integer >= 1, got {cfg.num_cols!r}")
    if cfg.num_levels * cfg.num_cols > MAX_TILES:
        raise ConfigError(
            f"terrain.num_levels x terrain.num_cols = {cfg.num_levels} x {cfg.num_cols} = "
            f"{cfg.num_levels * cfg.num_cols} tiles, more than the {MAX_TILES} a world may have"
        )
    for name, share in cfg.proportions.items():
        if name not in TERRAIN_TYPES:
            raise ConfigError(f"unknown terrain type {name!r}; expected one of {list(TERRAIN_TYPES)}")
        if isinstance(share, bool) or not isinstance(share, int | float) or not math.isfinite(share) or share < 0:
            raise ConfigError(f"terrain proportion of {name!r} must be a number >= 0, got {share!r}")
    total = sum(cfg.proportions.values())
    if not total > 0:
        raise ConfigError(f"terrain.proportions must sum to a positive number, got {cfg.proportions!r}")
    res, box = cfg.horizontal_res_m, cfg.box_res_m
    cells = cfg.tile_size_m / res
    if not cfg.tile_size_m > 0 or abs(cells - round(cells)) > 1e-6:
        raise ConfigError(f"terrain.tile_size_m {cfg.tile_size_m!r} must be a positive multiple of {res} m")
    if abs(res / box - round(res / box)) > 1e-6:
        raise ConfigError(f"terrain.box_res_m {box!r} must divide horizontal_res_m {res!r}")
    for name in TERRAIN_TYPES:  # the types the grid builds check their parameters
        if cfg.proportions.get(name, 0) > 0:
            cfg.types.of(name).check(cfg, name)
    if cfg.promote_distance_m is not None and not (
        isinstance(cfg.promote_distance_m, int | float) and 0.0 < cfg.promote_distance_m <= 0.5 * cfg.tile_size_m
    ):
        raise ConfigError(
            f"terrain.promote_distance_m must be None or a distance in (0, half a tile = {0.5 * cfg.tile_size_m}] m "
            f"(a robot spawned at the centre cannot end farther and stay on its tile), got {cfg.promote_distance_m!r}"
        )
    if not (isinstance(cfg.promote_tracking, int | float) and 0.0 <= cfg.promote_tracking <= 1.0):
        raise ConfigError(
            "terrain.promote_tracking must be a share of the commanded distance in [0, 1], "
            f"got {cfg.promote_tracking!r}"
        )
    if cfg.curriculum and cfg.promote_distance_m is None and not 0.0 < cfg.promote_threshold_m <= 0.5 * cfg.tile_size_m:
        raise ConfigError(
            f"terrain.platform_half_m {cfg.platform_half_m} sets a promotion distance of {cfg.promote_threshold_m} m, "
            f"beyond half a tile ({0.5 * cfg.tile_size_m} m); set terrain.promote_distance_m"
        )
    if cfg.max_init_level is not None and (
        not isinstance(cfg.max_init_level, int) or not 0 <= cfg.max_init_level < cfg.num_levels
    ):
        raise ConfigError(
            f"terrain.max_init_level must be None or an integer in [0, num_levels - 1 = {cfg.num_levels - 1}], "
            f"got {cfg.max_init_level!r}"
        )
    if cfg.init_levels not in INIT_LEVELS:
        raise ConfigError(f"terrain.init_levels must be one of {INIT_LEVELS}, got {cfg.init_levels!r}")
    if cfg.difficulties and (
        len(cfg.difficulties) != cfg.num_levels
        or not all(isinstance(d, int | float) and 0.0 <= d <= 1.0 for d in cfg.difficulties)
    ):
        raise ConfigError(
            f"terrain.difficulties must be empty or {cfg.num_levels} numbers in [0, 1] (one per level), "
            f"got {list(cfg.difficulties)}"
        )
    return cfg


LEGACY_TYPE_FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    "max_slope": (("slope_up", "max_slope"), ("slope_down", "max_slope")),
    "rough_min_m": (("rough", "min_m"),),
    "rough_max_m": (("rough", "max_m"),),
    "rough_res_m": (("rough", "res_m"),),
    "step_min_m": (("stairs_up", "step_min_m"), ("stairs_down", "step_min_m")),
    "step_max_m": (("stairs_up", "step_max_m"), ("stairs_down", "step_max_m")),
    "step_width_m": (("stairs_up", "step_width_m"), ("stairs_down", "step_width_m")),
    "num_obstacles": (("obstacles", "count"),),
    "obstacle_max_m": (("obstacles", "max_m"),),
}
"""Flat per-type fields of the terrain config before each type had its own, and where each went."""


def upgrade_terrain_dict(stored: dict) -> dict:
    """A stored terrain config (checkpoint, config.json) in today's layout.

    The flat per-type fields of older checkpoints move into ``types`` (``LEGACY_TYPE_FIELDS``); a
    current one is returned as is.
    """
    if not any(k in stored for k in LEGACY_TYPE_FIELDS):
        return stored
    out = {k: v for k, v in stored.items() if k not in LEGACY_TYPE_FIELDS}
    types: dict[str, dict] = {name: dict(v) for name, v in out.get("types", {}).items()}
    for old, places in LEGACY_TYPE_FIELDS.items():
        if old in stored:
            for name, key in places:
                types.setdefault(name, {})[key] = stored[old]
    out["types"] = types
    return out

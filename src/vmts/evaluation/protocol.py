"""The paper's evaluation protocol (Table "Evaluate Result"): its worlds, robot counts and statistics.

The paper deploys "128 robots across several terrains with fixed proportions" for 100 s and
reports velocity error, height error and survival time; it does not say which proportions,
levels or world sizes. Ours, fixed and documented here:

- **Robots per type**: the training proportions of the terrain types (``TerrainCfg.proportions``)
  split 128 robots by the largest-remainder rule (:func:`robot_counts`): with the default shares
  plane 13, slope_up 13, slope_down 13, rough 19, stairs_up 26, stairs_down 25, obstacles 19.
- **Levels**: each type's robots alternate between two difficulties, d = 1/3 and d = 2/3 (the
  training grid's levels 3 and 6 of 10: slopes 11 and 22 deg, stairs 0.093 and 0.137 m, rough
  +-0.047 and +-0.073 m, obstacles up to 0.10 and 0.15 m).
- **Worlds large enough to stay on the terrain**: each robot's world is one tile of the same type
  and difficulty as training's, but 48 m wide (training: 8 m) with the obstacle count scaled by
  the area so their density is training's. Commands are training's (|v| <= 0.54 m/s, resampled
  every 10 s), so a robot walks a random path of a few metres per command; the JSON reports the
  fraction of alive robot-time spent inside the terrain part of the tile (``on_terrain_fraction``,
  the goal is >= 0.95; with 8 m tiles it is far lower) and on its 2 m central spawn platform.
- **No resets**: a robot that falls stays fallen; survival = time to its first termination,
  capped at the duration; errors are averaged over its alive steps (see ``rollout_metrics``).
- **Seeds**: the whole run is repeated for ``num_seeds`` seeds (commands, spawn states, physics
  randomization); each figure is the mean over seeds with a 95% confidence interval from
  Student's t distribution (the paper gives none).
"""

from __future__ import annotations

import copy
import math
import statistics
from dataclasses import dataclass

import torch

from vmts.envs.commands import heading_yaw_rate, sample_commands
from vmts.envs.config import CommandsCfg
from vmts.errors import ConfigError
from vmts.terrain.config import TERRAIN_TYPES, TerrainCfg, validate_terrain_cfg

PAPER_DIFFICULTIES: tuple[float, ...] = (1.0 / 3.0, 2.0 / 3.0)
"""Difficulties of the protocol's rows (training levels 3 and 6 of 10)."""


@dataclass(frozen=True)
class Protocol:
    """Defaults of an evaluation protocol (``vmts eval --protocol NAME``; flags override them)."""

    name: str
    num_envs: int
    """Robots per seed."""
    duration_s: float
    """Seconds each robot runs."""
    num_seeds: int
    """Seeds the run is repeated for."""
    description: str


PROTOCOLS: dict[str, Protocol] = {
    "tile": Protocol("tile", 64, 20.0, 1, "training's 8 m tiles, robots on their column's tile at --terrain-level"),
    "paper": Protocol("paper", 128, 100.0, 3, "the paper's table: 128 robots, 100 s, 48 m worlds, d = 1/3 and 2/3"),
}
"""The evaluation protocols."""

PAPER_TILE_SIZE_M = 48.0
"""Side of each robot's world under the paper protocol (training tiles: 8 m)."""


def robot_counts(proportions: dict[str, float], num_robots: int) -> dict[str, int]:
    """Robots per terrain type: ``num_robots`` split by the shares, largest remainders first.

    Types are taken in ``TERRAIN_TYPES`` order; ties of remainder go to the earlier type. Types of
    share 0 get no robot. The counts sum to ``num_robots``.
    """
    shares = [(t, float(proportions.get(t, 0.0))) for t in TERRAIN_TYPES if proportions.get(t, 0.0) > 0]
    total = sum(s for _, s in shares)
    if not shares or not total > 0:
        raise ConfigError(f"terrain proportions must have a positive share, got {proportions!r}")
    exact = [num_robots * s / total for _, s in shares]
    counts = [math.floor(e) for e in exact]
    order = sorted(range(len(shares)), key=lambda i: (-(exact[i] - counts[i]), i))
    for i in order[: num_robots - sum(counts)]:
        counts[i] += 1
    return {t: c for (t, _), c in zip(shares, counts, strict=True)}


def paper_terrain_cfg(
    train: TerrainCfg, tile_size_m: float = PAPER_TILE_SIZE_M, difficulties: tuple[float, ...] = PAPER_DIFFICULTIES
) -> TerrainCfg:
    """The evaluation world: training's tile types and parameters, one column per type, the protocol's rows.

    Obstacles keep training's density: their count scales with the tile area outside the spawn platform.
    """
    cfg = copy.deepcopy(train)
    types = [t for t in TERRAIN_TYPES if train.proportions.get(t, 0.0) > 0]
    cfg.kind = "curriculum"
    cfg.curriculum = False
    cfg.proportions = dict.fromkeys(types, 1.0)
    cfg.num_cols = len(types)
    cfg.num_levels = len(difficulties)
    cfg.difficulties = tuple(float(d) for d in difficulties)
    cfg.max_init_level = None
    platform = (2 * train.platform_half_m) ** 2
    area = (tile_size_m**2 - platform) / (train.tile_size_m**2 - platform)
    cfg.types.obstacles.count = max(1, round(train.types.obstacles.count * area))
    cfg.tile_size_m = tile_size_m
    return validate_terrain_cfg(cfg)


def paper_placement(
    counts: dict[str, int], num_levels: int, device: torch.device | str = "cpu"
) -> tuple[torch.Tensor, torch.Tensor]:
    """[N] column and [N] row of every robot: type by type (one column each), rows alternating."""
    cols, rows = [], []
    for col, count in enumerate(counts.values()):
        cols += [col] * count
        rows += [j % num_levels for j in range(count)]
    return torch.tensor(cols, device=device), torch.tensor(rows, device=device)


T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip
"""Student's t quantile 0.975 for 1..30 degrees of freedom."""


def t_quantile_975(dof: int) -> float:
    """Two-sided 95% Student's t quantile for ``dof`` degrees of freedom (beyond 30: z + (z^3 + z) / (4 dof))."""
    if dof < 1:
        raise ConfigError(f"degrees of freedom must be >= 1, got {dof}")
    if dof <= len(T_975):
        return T_975[dof - 1]
    z = 1.959964
    return z + (z**3 + z) / (4 * dof)


def ci95(values: list[float]) -> float | None:
    """Half-width of the 95% confidence interval of the mean of ``values`` (None for fewer than 2)."""
    if len(values) < 2:
        return None
    return t_quantile_975(len(values) - 1) * statistics.stdev(values) / math.sqrt(len(values))


def robots_per_type(e: dict) -> dict[str, int]:
    """Robots of each terrain type of paper-protocol eval ``e`` (its ``policy.per_terrain_type``)."""
    return {t: m["num_robots"] for t, m in e["policy"]["per_terrain_type"].items()}


def paired_share(e: dict, ref: dict) -> tuple[float, float | None, bool]:
    """Survival of paper-protocol eval ``e`` as a share of eval ``ref``'s: (share, 95% half-width or None, paired).

    Paired (the same seeds and robots per type: the same worlds, commands and spawn states, e.g. a
    student and its teacher evaluated with ``--robots-from`` the student): the mean over seeds of
    e's survival / ref's, with the half-width of that mean (None for one seed). Otherwise the ratio
    of the two means, without an interval.
    """
    if not (e.get("seeds") == ref.get("seeds") and robots_per_type(e) == robots_per_type(ref)):
        return e["policy"]["survival_time_s"] / ref["policy"]["survival_time_s"], None, False
    ratios = [  # one seed: its run is the eval's policy (no per-seed list), and no interval
        a["survival_time_s"] / b["survival_time_s"]
        for a, b in zip(
            e.get("policy_per_seed", [e["policy"]]), ref.get("policy_per_seed", [ref["policy"]]), strict=True
        )
    ]
    return statistics.fmean(ratios), ci95(ratios), True


def aggregate_seeds(runs: list[dict]) -> tuple[dict, dict]:
    """Per-seed ``rollout_metrics`` dicts -> (means, 95% half-widths), overall and per terrain type.

    Both have the layout of one run's dict (``per_terrain_type`` included; ``num_robots`` is
    summed over seeds in the means and absent from the half-widths).
    """

    def level(dicts: list[dict]) -> tuple[dict, dict]:
        means, cis = {}, {}
        for k, v in dicts[0].items():
            if k == "num_robots":
                means[k] = int(sum(d[k] for d in dicts))
            elif isinstance(v, int | float):
                values = [float(d[k]) for d in dicts]
                means[k], cis[k] = statistics.fmean(values), ci95(values)
        return means, cis

    means, cis = level(runs)
    types = runs[0].get("per_terrain_type")
    if types:
        means["per_terrain_type"], cis["per_terrain_type"] = {}, {}
        for name in types:
            m, c = level([r["per_terrain_type"][name] for r in runs])
            means["per_terrain_type"][name], cis["per_terrain_type"][name] = m, c
    return means, cis


def ideal_on_terrain_fraction(
    commands: CommandsCfg,
    tile_size_m: float,
    duration_s: float = 100.0,
    num_robots: int = 128,
    seed: int = 0,
    dt: float = 0.02,
    rim_m: float = 0.5,
) -> float:
    """Share of robot-time a perfect command tracker spends inside the terrain part of its tile.

    Robots start at the tile centre and follow training's command process exactly (the real
    sampler, resampled every ``resampling_time_s``; heading commands steer the yaw), so this is
    the protocol's world-size check without physics: the share of time with the base within
    ``tile_size_m / 2 - rim_m`` of the centre (max norm).
    """
    g = torch.Generator().manual_seed(seed)
    cmd, heading = sample_commands(commands, num_robots, g, "cpu")
    yaw = torch.rand(num_robots, generator=g) * 2 * math.pi - math.pi
    xy = torch.zeros(num_robots, 2)
    every = max(1, round(commands.resampling_time_s / dt))
    inside = 0.0
    steps = round(duration_s / dt)
    for t in range(steps):
        if t > 0 and t % every == 0:
            cmd, heading = sample_commands(commands, num_robots, g, "cpu")
        rate = heading_yaw_rate(commands, heading, yaw) if commands.heading_command else cmd[:, 2]
        yaw = yaw + rate * dt
        c, s = torch.cos(yaw), torch.sin(yaw)
        xy = xy + dt * torch.stack([c * cmd[:, 0] - s * cmd[:, 1], s * cmd[:, 0] + c * cmd[:, 1]], dim=1)
        inside += float((xy.abs().amax(dim=1) <= tile_size_m / 2 - rim_m).float().mean())
    return inside / steps

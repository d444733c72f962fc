"""Placing robots on the curriculum grid: levels and columns set from outside (evaluation, resumed runs)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from vmts.errors import ConfigError
from vmts.terrain import TileTerrain

if TYPE_CHECKING:
    from vmts.envs.config import EnvCfg
    from vmts.sim import PhysicsBackend
    from vmts.terrain import FlatTerrain


class TerrainLevels:
    """Mixin of :class:`~vmts.envs.locomotion.LocomotionEnv`: its methods that move robots on the grid.

    It reads the env's ``cfg``, ``terrain``, ``sim``, ``num_envs`` and ``device``, and
    resets through ``_reset_envs``, ``_refresh_base_state`` and ``_update_heading_commands``.
    """

    cfg: EnvCfg
    terrain: FlatTerrain | TileTerrain
    sim: PhysicsBackend
    num_envs: int
    device: torch.device

    def _reset_envs(self, ids: torch.Tensor, curriculum: bool = True) -> None: ...
    def _refresh_base_state(self, qpos: torch.Tensor, qvel: torch.Tensor, ids: torch.Tensor | None = None) -> None: ...
    def _update_heading_commands(self) -> None: ...

    def place_on_level(self, level: int) -> None:
        """Move every robot to ``level`` of its terrain column and reset it there (evaluation, videos).

        Raises:
            ConfigError: the terrain has no levels, or ``level`` is outside them.
        """
        levels = getattr(self.terrain, "levels", None)
        if levels is None or not 0 <= level < self.cfg.terrain.num_levels:
            raise ConfigError(f"level {level} must be in [0, {self.cfg.terrain.num_levels}) of a curriculum terrain")
        self.set_terrain_levels(torch.full_like(levels, level))

    def set_terrain_levels(self, levels: torch.Tensor, columns: torch.Tensor | None = None) -> None:
        """Put every robot on [N] given levels (and columns) of the grid and reset it there.

        Args:
            levels: [N] row of each robot (resumed runs, evaluation).
            columns: [N] column (terrain type) of each robot; None keeps the columns.

        Raises:
            ConfigError: the terrain has no levels, or ``levels``/``columns`` has another shape or leaves the grid.
        """
        terrain = self.terrain
        same = columns is None or columns.shape == levels.shape
        if not (isinstance(terrain, TileTerrain) and levels.shape == terrain.levels.shape and same):
            own = getattr(terrain, "levels", None)
            shapes = tuple(levels.shape) if columns is None else (tuple(levels.shape), tuple(columns.shape))
            raise ConfigError(
                f"terrain levels/columns of shape {shapes} do not fit this env "
                f"({'no curriculum' if own is None else tuple(own.shape)})"
            )
        tc = self.cfg.terrain
        for name, v, hi in (("levels", levels, tc.num_levels), ("columns", columns, tc.num_cols)):
            if v is not None and v.numel() and not (int(v.min()) >= 0 and int(v.max()) < hi):
                raise ConfigError(f"terrain {name} must be in [0, {hi}), got {v.tolist()}")
        own = terrain.levels
        own[:] = levels.to(own.device)
        if columns is not None:
            terrain.cols[:] = columns.to(own.device)
        self._reset_envs(torch.arange(self.num_envs, device=self.device), curriculum=False)
        self._refresh_base_state(*self.sim.joint_state())
        self._update_heading_commands()

    def assign_tiles(self, ids: torch.Tensor) -> None:
        """Put envs into the MuJoCo worlds of their (possibly new, after the curriculum) tiles."""
        if isinstance(self.terrain, TileTerrain):
            self.sim.set_world(ids.tolist(), self.terrain.tile_ids[ids].tolist())

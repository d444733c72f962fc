"""Build the compiled MuJoCo scene: a robot MJCF plus the terrain's geometry."""

from __future__ import annotations

from typing import Protocol

import mujoco

from vmts.errors import ConfigError
from vmts.robots.p1 import load_robot_spec
from vmts.terrain.tiles import TileTerrain

OFFSCREEN_MAX = (1280, 720)
"""Largest (width, height) in pixels of the offscreen framebuffer, i.e. of ``play``/``depth`` frames."""


class TerrainGeometry(Protocol):
    """What the scene builder needs from a terrain."""

    def add_to_spec(self, spec: mujoco.MjSpec, tile_id: int = 0) -> None:
        """Add the terrain's geoms (of tile ``tile_id``, for a tile terrain) to the world body of ``spec``."""


def build_scene(
    terrain: TerrainGeometry, robot: str = "p1", tile_id: int | None = None, timestep_s: float | None = None
) -> mujoco.MjModel:
    """Compile robot + terrain (one tile of it where ``tile_id`` is given) + light and framebuffer.

    ``timestep_s`` overrides the physics step of the robot's MJCF (the env passes ``sim_dt_s``).
    """
    spec = load_robot_spec(robot)
    if timestep_s is not None:
        if not timestep_s > 0:
            raise ConfigError(f"timestep_s must be > 0, got {timestep_s!r}")
        spec.option.timestep = timestep_s
    terrain.add_to_spec(spec, 0 if tile_id is None else tile_id)
    light = spec.worldbody.add_light()
    light.pos = [0.0, 0.0, 5.0]
    light.dir = [0.0, 0.2, -1.0]
    light.castshadow = False
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_MAX
    return spec.compile()


def build_tile_models(terrain: TileTerrain, robot: str = "p1", timestep_s: float | None = None) -> list[mujoco.MjModel]:
    """One compiled model per tile of a tile terrain (index = tile id)."""
    models = []
    for t in range(len(terrain.tiles)):
        model = build_scene(terrain, robot, t, timestep_s)
        terrain.write_heightfields(model, t)
        models.append(model)
    return models

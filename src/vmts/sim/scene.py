"""Build the compiled MuJoCo scene: a robot MJCF plus the terrain's geometry."""

from __future__ import annotations

from typing import Protocol

import mujoco

from vmts.robots.p1 import load_robot_spec


class TerrainGeometry(Protocol):
    """What the scene builder needs from a terrain."""

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the terrain's geoms to the world body of ``spec``."""


def build_scene(terrain: TerrainGeometry, robot: str = "p1") -> mujoco.MjModel:
    """Compile robot + terrain + a light and an offscreen framebuffer for video."""
    spec = load_robot_spec(robot)
    terrain.add_to_spec(spec)
    light = spec.worldbody.add_light()
    light.pos = [0.0, 0.0, 5.0]
    light.dir = [0.0, 0.2, -1.0]
    light.castshadow = False
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    return spec.compile()

"""Terrain components: the ground the robots walk on, its heights and its categories."""

from vmts.terrain.flat import FlatTerrain

__all__ = ["FlatTerrain"]

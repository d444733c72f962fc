"""Sensors: the height map (grid lookup) and the ray-cast depth camera."""

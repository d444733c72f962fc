"""Terrain tiles for the MuJoCo Warp backend: one model whose terrain geoms differ per world.

The CPU backend gives every robot its own ``MjModel`` holding just its tile. One MuJoCo Warp
model serves all worlds, but its geom placement is per world: ``geom_pos``, ``geom_size``,
``geom_dataid`` (which heightfield a geom reads), ``geom_aabb`` and ``geom_rbound`` take a leading
dimension of the number of worlds. So the union model has fixed *slots* of terrain geoms, as many
of each type as the largest tile needs (here one plane, one heightfield and 36 boxes: 32 stair ring
boxes and the 4 frame boxes around a pit), and every heightfield of every tile as an asset of its
own. A world shows its tile by giving each slot the pose, size and heightfield of the tile's geom of
that type; the slots its tile does not use are parked 1 km below the ground, where nothing touches
them. Every tile's geoms come from its compiled CPU world (``vmts.sim.scene.build_tile_models``),
so both backends, the exact height query and the depth camera's meshes describe the same ground:
box risers stay exactly vertical, heightfields are the same assets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from vmts.errors import ConfigError
from vmts.robots.p1 import load_robot_spec

PARK_Z_M = -1000.0
"""Height of unused terrain slots (far below any tile)."""
SLOT_TYPES = (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD, mujoco.mjtGeom.mjGEOM_BOX)
"""Terrain geom types, in slot order."""
TERRAIN_FIELDS = ("geom_pos", "geom_size", "geom_dataid", "geom_aabb", "geom_rbound")
"""Per-world model fields that place a world's tile."""


@dataclass
class UnionTerrain:
    """The union model and, per world (tile), the values of the per-world fields of every geom."""

    model: mujoco.MjModel
    """Robot + terrain slots + every tile's heightfields."""
    slots: np.ndarray
    """[S] geom ids of the terrain slots in ``model``."""
    tables: dict[str, np.ndarray]
    """Per field of ``TERRAIN_FIELDS``: [num_tiles, ngeom, ...] values (robot geoms: the model's own)."""


def _terrain_geoms(m: mujoco.MjModel) -> list[int]:
    """Geoms of a compiled world that belong to the ground (not to the robot's kinematic tree)."""
    robot_roots = {int(m.body_rootid[b]) for b in range(1, m.nbody) if m.body_jntnum[b] > 0}
    return [g for g in range(m.ngeom) if int(m.body_rootid[m.geom_bodyid[g]]) not in robot_roots]


def build_union_terrain(worlds: Sequence[mujoco.MjModel], robot: str, timestep_s: float) -> UnionTerrain:
    """The union model of the tile worlds, and each tile's per-world field values.

    Raises:
        ConfigError: a world has a terrain geom that is neither a plane, a heightfield nor a box.
    """
    per_tile: list[dict[int, list[int]]] = []
    for k, w in enumerate(worlds):
        by_type: dict[int, list[int]] = {int(t): [] for t in SLOT_TYPES}
        for g in _terrain_geoms(w):
            t = int(w.geom_type[g])
            if t not in by_type:
                raise ConfigError(f"world {k}: terrain geom {g} of type {mujoco.mjtGeom(t).name} has no Warp slot")
            by_type[t].append(g)
        per_tile.append(by_type)
    counts = {int(t): max(len(p[int(t)]) for p in per_tile) for t in SLOT_TYPES}

    spec = load_robot_spec(robot)
    spec.option.timestep = timestep_s
    hfields: list[tuple[int, int]] = []  # (world, hfield id) of every asset, in asset order
    for k, w in enumerate(worlds):
        for h in range(w.nhfield):
            rows, cols = int(w.hfield_nrow[h]), int(w.hfield_ncol[h])
            spec.add_hfield(  # heights are written after compiling (MuJoCo rescales compile-time data)
                name=f"hf_{k}_{h}",
                nrow=rows,
                ncol=cols,
                size=w.hfield_size[h].tolist(),
                userdata=[0.5] * (rows * cols),
            )
            hfields.append((k, h))
    names = []
    for t in SLOT_TYPES:
        for j in range(counts[int(t)]):
            g = spec.worldbody.add_geom()
            g.name, g.type, g.pos, g.group = f"slot_{int(t)}_{j}", t, [0.0, 0.0, PARK_Z_M], 0
            g.contype, g.conaffinity = 1, 2
            g.friction = [1.0, 0.005, 0.0001]
            g.rgba = [0.55, 0.6, 0.55, 1.0]
            if t == mujoco.mjtGeom.mjGEOM_HFIELD:
                g.hfieldname = f"hf_{hfields[0][0]}_{hfields[0][1]}"  # any: each world sets its own
            else:
                g.size = [0.05, 0.05, 0.05]
            names.append(g.name)
    model = spec.compile()
    for a, (k, h) in enumerate(hfields):  # heights exactly as the tile worlds hold them
        w, n = worlds[k], int(worlds[k].hfield_nrow[h] * worlds[k].hfield_ncol[h])
        src, dst = int(w.hfield_adr[h]), int(model.hfield_adr[a])
        model.hfield_data[dst : dst + n] = w.hfield_data[src : src + n]
    slots = np.array([model.geom(n).id for n in names])
    asset = {kh: a for a, kh in enumerate(hfields)}

    tables = {f: np.repeat(getattr(model, f)[None], len(worlds), axis=0) for f in TERRAIN_FIELDS}
    tables["geom_aabb"] = tables["geom_aabb"].reshape(len(worlds), model.ngeom, 2, 3)
    for k, (w, by_type) in enumerate(zip(worlds, per_tile, strict=True)):
        at = 0
        for t in SLOT_TYPES:
            mine = by_type[int(t)]
            for j in range(counts[int(t)]):
                s = slots[at + j]
                if j < len(mine):
                    g = mine[j]
                    body = int(w.geom_bodyid[g])  # static bodies sit at the origin, unrotated
                    tables["geom_pos"][k, s] = w.geom_pos[g] + w.body_pos[body]
                    tables["geom_size"][k, s] = w.geom_size[g]
                    tables["geom_aabb"][k, s] = w.geom_aabb[g].reshape(2, 3)
                    tables["geom_rbound"][k, s] = w.geom_rbound[g]
                    if t == mujoco.mjtGeom.mjGEOM_HFIELD:
                        tables["geom_dataid"][k, s] = asset[(k, int(w.geom_dataid[g]))]
                else:
                    tables["geom_pos"][k, s] = [0.0, 0.0, PARK_Z_M]
            at += counts[int(t)]
    return UnionTerrain(model, slots, tables)

import math

import mujoco
import numpy as np
import pytest
import torch

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.rotations import yaw_quat
from vmts.sensors.height_map import (
    HeightMapCfg,
    foothold_edge_m,
    grid_points,
    height_map,
    height_map_from_ground,
    scan_points_w,
)
from vmts.sim.scene import build_tile_models
from vmts.sim.worlds import array_names, layout_key
from vmts.terrain import TERRAIN_TYPES, TerrainCfg, TileTerrain, validate_terrain_cfg
from vmts.terrain.curriculum import initial_levels, update_levels
from vmts.terrain.generator import column_types, generate_tiles
from vmts.terrain.tile import MIN_Z_RANGE_M


def small_cfg(**kw):
    cfg = TerrainCfg(kind="curriculum", num_levels=3, num_cols=7, **kw)
    return cfg


@pytest.fixture(scope="module")
def world():
    """One env per tile of a 3 x 7 grid (one column per type), each with its own model."""
    cfg = small_cfg(proportions={t: 1.0 for t in TERRAIN_TYPES})
    n = cfg.num_levels * cfg.num_cols
    terrain = TileTerrain(cfg, n, "cpu", torch.Generator().manual_seed(0))
    terrain.levels[:] = torch.arange(n) // cfg.num_cols
    terrain.cols[:] = torch.arange(n) % cfg.num_cols
    tile_models = build_tile_models(terrain)
    models = [tile_models[int(t)] for t in terrain.tile_ids]
    return terrain, models


def ray_down(model, data, x, y):
    geom = np.zeros(1, np.int32)
    d = mujoco.mj_ray(model, data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, 1, geom)
    return 5.0 - d, int(model.geom_group[geom[0]])  # group 0: terrain, 1-2: robot


def test_same_seed_same_world_other_seed_other_world():
    a, b = generate_tiles(small_cfg(seed=1)), generate_tiles(small_cfg(seed=1))
    c = generate_tiles(small_cfg(seed=2))
    for ta, tb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ta.vertices_m, tb.vertices_m)
        np.testing.assert_array_equal(ta.boxes, tb.boxes)
    rough = [i for i, t in enumerate(a) if t.type_name in ("rough", "obstacles")]
    assert rough and any(
        not np.array_equal(a[i].vertices_m, c[i].vertices_m) or not np.array_equal(a[i].boxes, c[i].boxes)
        for i in rough
    )


def test_height_query_matches_mj_ray(world):
    terrain, models = world
    rng = np.random.default_rng(0)
    checked = 0
    for env, model in enumerate(models):
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        pts = rng.uniform(-4.3, 4.3, size=(150, 2))
        tile = terrain.tiles[int(terrain.tile_ids[env])]
        if len(tile.boxes):  # add points within 2 mm of box edges (stair risers, obstacle borders)
            b = tile.boxes[rng.integers(0, len(tile.boxes), 100)]
            side = rng.choice([-1.0, 1.0], size=(100, 1))
            eps = rng.uniform(-0.002, 0.002, size=(100, 1))
            along = rng.uniform(-1, 1, size=(100, 1)) * b[:, 4:5]
            pts = np.concatenate([pts, np.hstack([b[:, :1] + side * b[:, 3:4] + eps, b[:, 1:2] + along])])
        q = terrain.height(torch.tensor(pts, dtype=torch.float32)[None], torch.tensor([env]))[0].numpy()
        for (x, y), hq in zip(pts, q, strict=True):
            h, group = ray_down(model, data, x, y)
            if group != 0:  # the robot itself
                continue
            assert abs(h - hq) < 1e-5, (env, tile.type_name, x, y, h, hq)  # the issue asks 1 mm
            checked += 1
    assert checked > 3000


def test_height_query_is_flat_ground_outside_the_tile(world):
    terrain, _ = world
    far = torch.tensor([[[4.0, 0.0], [0.0, -4.0], [4.05, 1.0], [-30.0, 2.0], [100.0, 100.0]]])
    for env in range(terrain.tile_ids.shape[0]):
        assert torch.allclose(terrain.height(far, torch.tensor([env])), torch.zeros(1, 5), atol=1e-6)  # rims: z = 0


def test_stair_risers_are_vertical(world):
    terrain, models = world
    env = next(
        i
        for i in range(len(models))
        if terrain.tiles[int(terrain.tile_ids[i])].type_name == "stairs_down"
        and terrain.tiles[int(terrain.tile_ids[i])].level == 2
    )
    model = models[env]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cfg = terrain.cfg
    st = cfg.types.stairs_down
    h = st.step_min_m + (st.step_max_m - st.step_min_m) * cfg.difficulty(2)
    n = int((cfg.tile_size_m / 2 - 0.5 - cfg.platform_half_m) // st.step_width_m)
    outer = cfg.platform_half_m + (n - 1) * st.step_width_m  # lowest step's edge
    geom = np.zeros(1, np.int32)
    for z in (0.2 * h, 0.5 * h, 0.8 * h):  # horizontal rays along -x into the first riser
        dist = mujoco.mj_ray(model, data, np.array([3.9, 0.3, z]), np.array([-1.0, 0.0, 0.0]), None, 1, 1, geom)
        assert abs((3.9 - dist) - outer) < 1e-6


def test_column_types_follow_proportions():
    cfg = TerrainCfg(kind="curriculum", num_cols=10, proportions={"plane": 0.5, "stairs_up": 0.5})
    names = [TERRAIN_TYPES[t] for t in column_types(cfg)]
    assert names == ["plane"] * 5 + ["stairs_up"] * 5


def test_top_level_reaches_paper_claims():
    cfg = TerrainCfg(kind="curriculum")
    d = cfg.difficulty(cfg.num_levels - 1)
    st = cfg.types.stairs_up
    assert st.step_min_m + (st.step_max_m - st.step_min_m) * d >= 0.15
    assert math.degrees(math.atan(cfg.types.slope_up.max_slope * d)) >= 30.0


def test_curriculum_promote_demote():
    levels = torch.tensor([3, 3, 3, 0, 9, 3, 3, 3])
    walked = torch.tensor([4.5, 1.0, 1.0, 0.0, 5.0, 4.5, 3.0, 3.0])  # straight-line distance from the spawn
    progress = torch.tensor([8.0, 1.0, 6.0, 0.0, 9.0, 3.5, 8.0, 7.0])  # credited along the commanded path
    asked = torch.tensor([10.0, 10.0, 10.0, 10.0, 10.0, 6.0, 10.0, 10.0])
    survived = torch.tensor([True, True, True, True, True, True, False, True])
    new = update_levels(levels, walked, progress, asked, survived, 10, 2.0, 0.75, torch.Generator().manual_seed(0))
    # up (8 >= 0.75 x 10), down (1 < 5), stay (an arc: 1 m from the spawn but 6 >= 5 m along it), clipped at 0
    assert new[:4].tolist() == [4, 2, 3, 0]
    assert 0 <= int(new[4]) < 10  # solved the top level -> a random level
    assert int(new[5]) == 3  # out of the centre but credited 3.5 of 6 m (< 4.5): not promoted, >= 3: stays
    assert int(new[6]) == 3  # fell: never promoted, credited 8 >= 5: not demoted
    assert int(new[7]) == 3  # credited 7 of 10 m (< 7.5): stays
    half = update_levels(levels, walked, progress, asked, survived, 10, 2.0, TerrainCfg().promote_tracking)
    assert TerrainCfg().promote_tracking == 0.5 and half[[5, 6, 7]].tolist() == [4, 3, 4]  # 3.5/6, fell, 7/10


def test_curriculum_promotes_ideal_trackers_out_of_the_centre_and_no_faller_staller_or_drifter():
    from vmts.envs.commands import ideal_tracker_episodes
    from vmts.envs.config import CommandsCfg

    cfg = TerrainCfg()
    far = cfg.promote_threshold_m
    assert far == 2.0  # out of the 2 m x 2 m platform
    distance, progress, asked = ideal_tracker_episodes(CommandsCfg(), 2000, torch.Generator().manual_seed(0))
    n = len(distance)
    start = torch.full((n,), 4)
    lived = torch.ones(n, dtype=torch.bool)

    def rule(d: torch.Tensor, p: torch.Tensor, a: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        return update_levels(start, d, p, a, s, cfg.num_levels, far, cfg.promote_tracking)

    new = rule(distance, progress, asked, lived)
    out = distance > far  # the episodes whose commands carry the robot out of the centre
    assert 0.7 < float(out.float().mean()) < 0.9
    assert float((new[out] > 4).float().mean()) >= 0.9 and not (new < 4).any()
    assert not (rule(distance, progress, asked, ~lived) > 4).any()  # the same walks ended by a fall
    assert not (rule(torch.zeros(n), torch.zeros(n), asked, lived) > 4).any()  # stalled at the spawn
    assert not (rule(distance, torch.zeros(n), torch.zeros(n), lived) > 4).any()  # drifted with no command
    slow = rule(0.4 * distance, 0.4 * progress, asked, lived)  # 40% of every command: not competent yet
    assert not (slow > 4).any() and torch.equal(slow < 4, asked > 0)  # demoted, as legged_gym demotes
    fair = rule(0.6 * distance, 0.6 * progress, asked, lived)  # 60%: the trained teachers' median share
    assert torch.equal(fair > 4, 0.6 * distance > far) and not (fair < 4).any()


def test_height_map_layout_and_yaw_on_a_hand_built_slope():
    cfg = HeightMapCfg(size_x=3, size_y=2, resolution_m=0.1, offset_m=0.0, clip_m=10.0, scale=1.0)
    pts = grid_points(cfg)
    torch.testing.assert_close(
        pts[:, :2],
        torch.tensor([[-0.1, -0.05], [-0.1, 0.05], [0.0, -0.05], [0.0, 0.05], [0.1, -0.05], [0.1, 0.05]]),
    )
    slope = lambda xy: 0.5 * xy[..., 0]  # noqa: E731  h = 0.5 x (world)
    base = torch.tensor([[1.0, 2.0, 0.8], [1.0, 2.0, 0.8]])
    quat = yaw_quat(torch.tensor([0.0, math.pi / 2]))
    m = height_map(cfg, base, quat, slope, pts)
    # yaw 0: forward = world +x, so heights rise with the grid's x index: 0.8 - 0.5 (1 + dx)
    torch.testing.assert_close(m[0], torch.tensor([0.35, 0.35, 0.3, 0.3, 0.25, 0.25]))
    # yaw 90 deg: forward = world +y, left = world -x: heights vary with the grid's y index only
    torch.testing.assert_close(m[1], torch.tensor([0.275, 0.325, 0.275, 0.325, 0.275, 0.325]))


def _map_of(ground, cfg=None, base_z=0.66):
    """[1, P] the clean map of the default 11 x 11 grid over ground h(x, y) (m, the grid's frame)."""
    cfg = cfg or HeightMapCfg()
    pts = grid_points(cfg)
    return height_map_from_ground(cfg, torch.tensor([base_z]), ground(pts[:, 0], pts[:, 1])[None], noisy=False)


def test_the_edge_under_the_next_footholds_by_hand():
    cfg = HeightMapCfg()  # 11 x 11 at 0.1 m: the strip x in [-0.1, 0.3], |y| <= 0.1 is rows 4-8, columns 4-6
    edge = lambda ground: foothold_edge_m(cfg, _map_of(ground)).item()  # noqa: E731
    assert edge(lambda x, y: torch.zeros_like(x)) == pytest.approx(0.0, abs=1e-6)
    # a 15 cm riser between x = 0.1 and 0.2: the second difference is +-0.15 m at both points beside it
    assert edge(lambda x, y: 0.15 * (x > 0.15).float()) == pytest.approx(0.15, abs=1e-5)
    # a constant 30 deg slope has no break; its foot at x = 0 breaks by 0.1 tan(30 deg) = 0.0577 m
    assert edge(lambda x, y: math.tan(math.radians(30)) * x) == pytest.approx(0.0, abs=1e-5)
    kink = edge(lambda x, y: math.tan(math.radians(30)) * x.clamp(min=0))
    assert kink == pytest.approx(0.1 * math.tan(math.radians(30)), abs=1e-5)
    # a riser between x = 0.4 and 0.5 only the unscored neighbour row sees; one beside the strip none
    assert edge(lambda x, y: 0.15 * (x > 0.45).float()) == pytest.approx(0.0, abs=1e-6)
    assert edge(lambda x, y: 0.15 * ((x > 0.15) & (y.abs() > 0.15)).float()) == pytest.approx(0.0, abs=1e-6)
    # a riser behind the base at x = -0.15 is under the hind foot: scored
    assert edge(lambda x, y: 0.12 * (x > -0.15).float()) == pytest.approx(0.12, abs=1e-5)


def test_a_bad_map_for_the_foothold_edge_is_refused():
    from vmts.errors import ConfigError

    with pytest.raises(ConfigError, match="a height map of 11 x 11 points has 121 values, got 120"):
        foothold_edge_m(HeightMapCfg(), torch.zeros(1, 120))
    with pytest.raises(ConfigError, match="holds no point of the 2 x 11 map"):
        foothold_edge_m(HeightMapCfg(size_x=2), torch.zeros(1, 22))


def test_bad_terrain_values():
    with pytest.raises(ValueError, match="must sum to a positive number"):
        validate_terrain_cfg(TerrainCfg(proportions={"plane": 0.0}))
    with pytest.raises(ValueError, match="unknown terrain type 'lava'"):
        validate_terrain_cfg(TerrainCfg(proportions={"lava": 1.0}))
    with pytest.raises(ValueError, match="tile_size_m 3.0 is too small for a staircase"):
        validate_terrain_cfg(TerrainCfg(tile_size_m=3.0))
    with pytest.raises(ValueError, match="num_levels must be an integer >= 1, got 0"):
        validate_terrain_cfg(TerrainCfg(num_levels=0))
    rough = TerrainCfg()
    rough.types.rough.res_m = 0.25
    with pytest.raises(ValueError, match=r"terrain.types.rough.res_m 0.25 must be a multiple of horizontal_res_m 0.1"):
        validate_terrain_cfg(rough)
    with pytest.raises(ValueError, match="unknown terrain kind 'moon'"):
        validate_terrain_cfg(TerrainCfg(kind="moon"))
    with pytest.raises(ValueError, match=r"init_levels must be one of \('random', 'even'\), got 'sorted'"):
        validate_terrain_cfg(TerrainCfg(init_levels="sorted"))


def test_physics_collides_with_every_tile_where_the_height_query_says(world):
    """A foot sphere placed 12 mm into the ground (per the height query) touches a ground geom there.

    Its deepest penetration is the 12 mm on a flat patch and more where the ground under the sphere
    rises (slopes, rough ground, risers), never less: a surface missing from the physics or lower
    than the query would show here.
    """
    terrain, models = world
    rng = np.random.default_rng(1)
    for env, model in enumerate(models):
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        foot = model.geom("foot_L").id
        offset = data.geom_xpos[foot] - data.qpos[:3]
        tile = terrain.tiles[int(terrain.tile_ids[env])]
        pts = rng.uniform(-3.5, 3.5, size=(8, 2))
        if len(tile.boxes):
            pts = np.concatenate([pts, tile.boxes[rng.integers(0, len(tile.boxes), 4), :2] + 0.01])
        h = terrain.height(torch.tensor(pts, dtype=torch.float32)[None], torch.tensor([env]))[0].numpy()
        for (x, y), z in zip(pts, h, strict=True):
            data.qpos[:3] = np.array([x, y, z + 0.032 - 0.012]) - offset
            mujoco.mj_forward(model, data)
            hits = [c.dist for c in data.contact[: data.ncon] if foot in (c.geom1, c.geom2)]
            assert hits, (tile.type_name, x, y, z)
            assert -0.045 < min(hits) < -0.012 + 1e-3, (tile.type_name, x, y, z, hits)


def test_obstacles_spread_evenly_over_the_four_sides():
    cfg = small_cfg(proportions={"obstacles": 1.0})
    for tile in generate_tiles(cfg):
        groups = tile.box_groups
        assert np.bincount(groups, minlength=4).tolist() == [cfg.types.obstacles.count // 4] * 4
        cx, cy = tile.boxes[:, 0], tile.boxes[:, 1]
        side = np.where(np.abs(cy) >= np.abs(cx), np.where(cy > 0, 0, 1), np.where(cx > 0, 2, 3))
        assert np.array_equal(side, groups)
        edge = np.maximum(np.abs(cx) + tile.boxes[:, 3], np.abs(cy) + tile.boxes[:, 4])
        assert edge.max() <= cfg.tile_size_m / 2 - 0.5 + 1e-9  # 0.5 m clear of the tile edge


def test_tiles_of_a_type_share_one_layout_and_heightfields_span_their_tile(world):
    """Moving an env within its column is an in-place copy; a heightfield covers just its tile's heights."""
    terrain, models = world
    names = array_names(models[0])
    keys: dict[str, set] = {}
    for env, model in enumerate(models):
        tile = terrain.tiles[int(terrain.tile_ids[env])]
        keys.setdefault(tile.type_name, set()).add(layout_key(model, names))
        if tile.hfield_vertices_m is not None:
            low, span = tile.hfield_z_m
            g = model.geom("hfield").id
            assert model.geom_pos[g, 2] == low and model.hfield_size[0, 2] == span
            lo, hi = tile.hfield_vertices_m.min(), tile.hfield_vertices_m.max()
            assert math.isclose(lo, low, abs_tol=1e-6)
            assert math.isclose(hi, low + span, abs_tol=1e-6) or (span == MIN_Z_RANGE_M and hi <= low + span)
    assert all(len(k) == 1 for k in keys.values()) and len(keys) == len(TERRAIN_TYPES)


def test_curriculum_move_gives_the_env_exactly_its_new_tiles_world():
    cfg = EnvCfg(num_envs=7, nthread=1, seed=0)
    cfg.terrain = small_cfg(proportions={t: 1.0 for t in TERRAIN_TYPES}, max_init_level=0)
    env = LocomotionEnv(cfg)
    tiles = build_tile_models(env.terrain)
    env.terrain.levels[:] = torch.tensor([2, 1, 2, 1, 2, 1, 2])
    env.assign_tiles(torch.arange(7))
    randomized = {"body_mass", "body_ipos", "geom_friction", "actuator_gainprm", "actuator_biasprm"}
    for i in range(7):
        mine, ref = env.sim.model_of(i), tiles[int(env.terrain.tile_ids[i])]
        for name in array_names(ref):
            if name not in randomized:
                assert np.array_equal(getattr(mine, name), getattr(ref, name)), (i, name)
    env.close()


def test_level_stats_per_type():
    cfg = small_cfg(proportions={"plane": 1.0, "rough": 1.0})
    terrain = TileTerrain(cfg, 4, "cpu", torch.Generator().manual_seed(0))
    terrain.cols[:] = torch.tensor([0, 0, 6, 6])  # columns 0-2: plane, 3-6: rough
    terrain.levels[:] = torch.tensor([0, 1, 2, 2])
    assert terrain.level_stats() == {"terrain_level": 1.25, "terrain_level/plane": 0.5, "terrain_level/rough": 2.0}


@pytest.mark.parametrize(("promote_m", "expected"), [(None, [2, 0]), (3.0, [1, 0])])
def test_curriculum_reset_uses_the_configured_promotion_distance(promote_m, expected):
    # both robots walked 2.5 m out and were credited 2.5 m of a 3 m command: promoted past 2 m only;
    # the second was credited 1 m of 3 m: demoted either way
    cfg = small_cfg(proportions={"plane": 1.0}, promote_distance_m=promote_m)
    terrain = TileTerrain(cfg, 2, "cpu", torch.Generator().manual_seed(0))
    terrain.levels[:] = 1
    ids = torch.tensor([0, 1])
    alive = torch.tensor([True, True])
    terrain.reset(ids, torch.tensor([2.5, 2.5]), torch.tensor([2.5, 1.0]), torch.tensor([3.0, 3.0]), alive)
    assert terrain.levels.tolist() == expected


def test_every_category_map_covers_every_tile_type_and_names_its_categories():
    from vmts.terrain.categories import CATEGORY_MAPS, CATEGORY_NAMES, terrain_category

    for name, table in CATEGORY_MAPS.items():
        assert len(table) == len(TERRAIN_TYPES), name
        assert sorted(set(table)) == list(range(len(CATEGORY_NAMES[name]))), name
    one_hot = terrain_category(torch.arange(len(TERRAIN_TYPES)), "paper")
    assert one_hot.argmax(dim=1).tolist() == [0, 1, 1, 2, 3, 3, 3] and one_hot.shape == (7, 4)


@pytest.mark.parametrize("bad", [-0.1, 1.5, "0.5"])
def test_promote_tracking_out_of_range_is_refused(bad):
    from vmts.terrain import validate_terrain_cfg

    with pytest.raises(ValueError, match=r"terrain.promote_tracking must be a share of the commanded distance"):
        validate_terrain_cfg(TerrainCfg(promote_tracking=bad))


def test_every_category_map_covers_every_terrain_type():
    from vmts.errors import ConfigError
    from vmts.terrain.categories import CATEGORY_NAMES, check_category_maps

    with pytest.raises(ConfigError, match=r"CATEGORY_MAPS\['paper'\] has 6 entries for the 7 terrain types"):
        check_category_maps({"paper": (0, 1, 1, 2, 3, 3)}, CATEGORY_NAMES)
    with pytest.raises(ConfigError, match="a category without a name"):
        check_category_maps({"paper": (0, 1, 1, 2, 3, 3, 4)}, CATEGORY_NAMES)


def test_old_flat_terrain_fields_move_to_their_tile_types():
    """A checkpoint from before the per-type configs loads with its values in the types' fields."""
    from vmts.terrain.config import upgrade_terrain_dict
    from vmts.training.cfg_io import from_dict

    old = {"kind": "curriculum", "max_slope": 0.4, "rough_res_m": 0.3, "step_max_m": 0.15, "num_obstacles": 8}
    cfg = from_dict(TerrainCfg, upgrade_terrain_dict(old))
    assert cfg.kind == "curriculum"
    assert cfg.types.slope_up.max_slope == cfg.types.slope_down.max_slope == 0.4
    assert cfg.types.rough.res_m == 0.3 and cfg.types.rough.min_m == 0.02  # unset: the default
    assert cfg.types.stairs_up.step_max_m == cfg.types.stairs_down.step_max_m == 0.15
    assert cfg.types.obstacles.count == 8
    new = {"kind": "flat", "types": {"rough": {"res_m": 0.4}}}
    assert upgrade_terrain_dict(new) is new  # today's layout passes as it is


def test_tile_type_parameters_are_checked_with_their_dotted_names():
    cfg = TerrainCfg(kind="curriculum")
    cfg.types.stairs_up.step_min_m = 0.3  # above step_max_m
    with pytest.raises(ValueError, match=r"terrain.types.stairs_up.step_min_m 0.3 must be <= step_max_m 0.18"):
        validate_terrain_cfg(cfg)
    cfg = TerrainCfg(kind="curriculum")
    cfg.types.obstacles.count = 0
    with pytest.raises(ValueError, match=r"terrain.types.obstacles.count must be an integer >= 1, got 0"):
        validate_terrain_cfg(cfg)
    cfg.proportions["obstacles"] = 0.0  # a type the grid does not build is not checked
    validate_terrain_cfg(cfg)
    cfg = TerrainCfg(kind="curriculum")
    cfg.types.slope_down.max_slope = -0.1
    with pytest.raises(ValueError, match=r"terrain.types.slope_down.max_slope must be a number >= 0, got -0.1"):
        validate_terrain_cfg(cfg)


def test_the_generated_world_is_the_one_of_before_the_tile_types():
    """A 4 x 7 world of every type, hashed: the same bytes as the generator before each type had its own
    config class (a refactor of the generator must not move a single vertex or draw)."""
    import hashlib

    cfg = TerrainCfg(kind="curriculum", num_levels=4, num_cols=7, seed=3)
    h = hashlib.sha256()
    for t in generate_tiles(cfg):
        for a in (t.vertices_m, t.boxes, t.hfield_vertices_m, t.box_groups):
            if a is not None:
                h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((t.type_index, t.level, t.ground, t.hfield_z_m, t.surround, t.floor_m)).encode())
    assert h.hexdigest()[:16] == "e89a97a9ba783ce9"


def test_a_grid_per_robot_is_turned_by_its_yaw():
    """``scan_points_w`` with [N, P, 2] offsets: robot 1 faces world +y, so its +5 cm forward shift
    moves its points by +5 cm in world y."""
    pts = grid_points(HeightMapCfg(size_x=1, size_y=2, resolution_m=0.1))[:, :2]  # (0, -0.05), (0, 0.05)
    shift = torch.tensor([[0.05, 0.0], [0.05, 0.0]])
    base = torch.tensor([[1.0, 2.0, 0.8], [1.0, 2.0, 0.8]])
    quat = yaw_quat(torch.tensor([0.0, math.pi / 2]))
    w = scan_points_w(base, quat, pts[None] + shift[:, None])
    torch.testing.assert_close(w[0], torch.tensor([[1.05, 1.95], [1.05, 2.05]]))
    torch.testing.assert_close(w[1], torch.tensor([[1.05, 2.05], [0.95, 2.05]]))


def _slope_env(**height_map) -> LocomotionEnv:
    cfg = EnvCfg(num_envs=6, seed=3)
    cfg.terrain = small_cfg(proportions={"slope_up": 1.0}, max_init_level=2)
    cfg.height_map = HeightMapCfg(**height_map)
    return LocomotionEnv(cfg, observed_groups=("policy", "height_map", "critic"))


def test_the_actor_map_is_read_on_a_grid_shifted_per_robot_and_the_critic_on_the_true_one():
    clean, shifted = _slope_env(), _slope_env(shift_m=0.05)
    o_clean, o_shift = clean.get_observations(), shifted.get_observations()
    # same seed, same robots, same world: the critic's map is the true one in both
    torch.testing.assert_close(o_shift["critic"], o_clean["critic"])
    torch.testing.assert_close(o_clean["height_map"], o_clean["critic"][:, -121:])
    shift = shifted.map_shift_b.clone()
    assert shift.abs().max() <= 0.05 and shift.abs().min() > 0
    # the actor reads the terrain under the shifted points, turned by each robot's yaw
    grid = shifted.height_points_b[None, :, :2] + shift[:, None]
    ground = shifted.terrain.height(scan_points_w(shifted.base_pos_w, shifted.base_quat, grid))
    expected = torch.clamp(shifted.base_pos_w[:, 2:3] - 0.5 - ground, -1, 1) * 5.0
    torch.testing.assert_close(o_shift["height_map"], expected)
    assert not torch.allclose(o_shift["height_map"], o_clean["height_map"])
    # held for the episode, drawn anew at a reset
    shifted.step(torch.zeros(6, 6))
    torch.testing.assert_close(shifted.map_shift_b, shift)
    shifted._reset_envs(torch.tensor([0]), curriculum=False)
    assert not torch.equal(shifted.map_shift_b[0], shift[0])
    torch.testing.assert_close(shifted.map_shift_b[1:], shift[1:])


def test_height_noise_is_the_actors_only_and_within_its_half_width():
    clean, noisy = _slope_env(), _slope_env(noise_m=0.1)
    o_clean, o_noisy = clean.get_observations(), noisy.get_observations()
    torch.testing.assert_close(o_noisy["critic"], o_clean["critic"])
    gap = (o_noisy["height_map"] - o_clean["height_map"]).abs()  # in scaled units: 5 per m
    unclipped = o_clean["height_map"].abs() < 4.4
    assert gap[unclipped].max() <= 0.1 * 5.0 + 1e-5 and gap[unclipped].mean() > 0.1


@pytest.mark.parametrize(("field", "value"), [("noise_m", -0.1), ("shift_m", float("nan"))])
def test_negative_or_nan_height_map_noise_is_refused(field, value):
    with pytest.raises(ValueError, match=rf"env.height_map.{field} must be a half-width >= 0 m, got {value}"):
        _slope_env(**{field: value})


def test_initial_levels_even_deals_each_type_over_the_rows():
    types = torch.tensor([0, 0, 0, 1, 1, 0, 1])  # type 0: robots 0, 1, 2, 5; type 1: robots 3, 4, 6
    offsets = torch.randint(0, 3, (2,), generator=torch.Generator().manual_seed(5))
    got = initial_levels(types, 2, "even", torch.Generator().manual_seed(5), 2)
    a, b = offsets.tolist()  # each type's first row; then in turn over rows 0, 1, 2
    assert got.tolist() == [a, (a + 1) % 3, (a + 2) % 3, b, (b + 1) % 3, a, (b + 2) % 3]
    with pytest.raises(ValueError, match="init_levels must be one of .*, got 'sorted'"):
        initial_levels(types, 2, "sorted", torch.Generator(), 2)


def test_initial_levels_even_balances_rows_and_random_is_legged_gyms_draw():
    types = torch.arange(256) * 20 // 256 % 7  # ~36 robots per type, in runs of ~13 (a column each)
    even = initial_levels(types, 9, "even", torch.Generator().manual_seed(2), 7)
    for t in range(7):
        counts = torch.bincount(even[types == t], minlength=10)
        assert int(counts.max() - counts.min()) <= 1, (t, counts.tolist())
    drawn = initial_levels(types, 9, "random", torch.Generator().manual_seed(2), 7)
    assert torch.equal(drawn, torch.randint(0, 10, (256,), generator=torch.Generator().manual_seed(2)))
    spread = [torch.bincount(drawn[types == t], minlength=10) for t in range(7)]
    assert max(int(c.max() - c.min()) for c in spread) >= 3  # at random, rows of one type differ by several


def test_tile_terrain_places_robots_evenly():
    cfg = small_cfg(proportions={"plane": 1.0, "stairs_up": 1.0}, init_levels="even", max_init_level=2)
    terrain = TileTerrain(cfg, 12, "cpu", torch.Generator().manual_seed(0))
    for t in terrain.terrain_type().unique():
        assert torch.bincount(terrain.levels[terrain.terrain_type() == t], minlength=3).tolist() == [2, 2, 2]

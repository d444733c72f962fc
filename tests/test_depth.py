import math
import warnings

import numpy as np
import pytest
import torch
from depth_reference import TERRAIN_AND_LEGS, mj_ray_depth

from vmts.envs import EnvCfg, LocomotionEnv
from vmts.sensors.depth_camera import DepthCamera, DepthCameraCfg, focal_from_hfov, validate_depth_cfg
from vmts.sensors.raycaster import MeshRaycaster, resolve_device
from vmts.terrain import TERRAIN_TYPES


def wall_and_floor():
    """A wall x = 2 and a floor z = -1, as one mesh."""
    v = np.array(
        [[2, -9, -9], [2, 9, -9], [2, 9, 9], [2, -9, 9], [-9, -9, -1], [9, -9, -1], [9, 9, -1], [-9, 9, -1]],
        dtype=np.float32,
    )
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], dtype=np.int32)
    return v, f


def test_intrinsics_against_hand_computed_rays():
    rc = MeshRaycaster([wall_and_floor()], "cpu", num_threads=1)
    f = focal_from_hfov(5, 90.0)
    assert abs(f - 2.5) < 1e-9  # 0.5 W / tan(45 deg)
    eye = torch.eye(3)[None]
    d = rc.render(torch.tensor([0]), torch.zeros(1, 3), eye, torch.tensor([f]), 5, 3, 20.0)[0]
    # row 1 (v = 0) looks at the wall: z-depth 2 m for every column, although the range grows sideways
    torch.testing.assert_close(d[1], torch.full((5,), 2.0))
    # a camera pitched 60 deg down looks at the floor z = -1
    pitch = math.radians(60)  # optical axis 60 deg down
    rot = torch.tensor(
        [[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]],
        dtype=torch.float32,
    )[None]
    d = rc.render(torch.tensor([0]), torch.zeros(1, 3), rot, torch.tensor([f]), 5, 3, 20.0)[0]
    # centre pixel: range 1 / sin 60 to the floor, z-depth = range (on the axis)
    assert abs(float(d[1, 2]) - 1 / math.sin(pitch)) < 1e-5
    # top row (v = -1): ray (1, 0, 1/f) in the camera, its angle below horizontal is 60 - atan(1/f)
    ang = pitch - math.atan(1 / f)
    rng = 1 / math.sin(ang)
    assert abs(float(d[0, 2]) - rng * math.cos(math.atan(1 / f))) < 1e-5


def _student_env(n=4, **kw):
    cfg = EnvCfg(num_envs=n, nthread=1, seed=2)
    cfg.terrain.kind = "curriculum"
    cfg.terrain.num_levels = 4
    cfg.terrain.num_cols = 7
    cfg.terrain.proportions = dict.fromkeys(TERRAIN_TYPES, 1.0)
    cfg.depth_camera.enabled = True
    cfg.depth_camera.width, cfg.depth_camera.height = 24, 16
    cfg.depth_camera.noise_std_m = 0.0
    for k, v in kw.items():
        setattr(cfg.depth_camera, k, v)
    return LocomotionEnv(cfg)


def test_every_pixel_matches_mj_ray():
    env = _student_env(n=7)  # one env per terrain type
    assert len(set(env.terrain.terrain_type().tolist())) == 7
    for _ in range(3):
        env.step(torch.zeros(7, 6))
    cam, cfg = env.camera, env.camera.cfg
    depth = cam.capture(env.terrain.mesh_index(), env.base_pos_w, env.base_quat)
    pos, rot = (t.double().numpy() for t in cam.pose(env.base_pos_w, env.base_quat))
    for e in range(7):
        m, data, f = env.sim.model_of(e), env.sim.data_of(e), float(cam.focal_px[e])
        ref, _ = mj_ray_depth(m, data, pos[e], rot[e], f, (cfg.width, cfg.height), cfg.far_m, cam.max_range_m)
        np.testing.assert_allclose(depth[e].flatten().double().numpy(), ref, atol=1e-3, err_msg=f"env {e}")
    env.close()


def test_randomization_ranges():
    env = _student_env(n=200)
    cam = env.camera
    off = (cam.mount_pos_b - cam.nominal_pos_b) * 1000
    assert off[:, 0].abs().max() <= 5.0 and off[:, 1].abs().max() <= 10.0 and off[:, 2].abs().max() == 0
    assert off[:, 0].abs().max() > 3.0  # actually randomized
    pitch = torch.rad2deg(cam.mount_pitch) - math.degrees(1.0638)
    assert pitch.abs().max() <= 1.0 + 1e-4
    fov = torch.rad2deg(2 * torch.atan(0.5 * cam.cfg.width / cam.focal_px))
    assert fov.min() >= 86.0 - 1e-3 and fov.max() <= 88.0 + 1e-3
    env.close()


class CountingCaster:
    """Returns frame k (all pixels = k) on its k-th render."""

    def __init__(self):
        self.calls = 0

    def render(self, env_mesh, pos, rot, focal, w, h, max_range, legs=None, plane_z=None):
        assert env_mesh.shape[0] == pos.shape[0] == rot.shape[0] == focal.shape[0]
        self.calls += 1
        return torch.full((pos.shape[0], h, w), float(self.calls))


@pytest.mark.parametrize("latency", [0, 1])
def test_refresh_period_and_latency(latency):
    cfg = DepthCameraCfg(enabled=True, width=4, height=4, update_period_steps=5, latency_frames=latency, far_m=100.0)
    cam = DepthCamera(cfg, CountingCaster(), 1, torch.device("cpu"), torch.Generator())
    ids, z3, q = torch.tensor([0]), torch.zeros(1, 3), torch.tensor([[1.0, 0, 0, 0]])
    cam.reset(ids, ids, z3, q)  # frame 1
    seen = []
    for step in range(1, 16):
        cam.step(torch.tensor([step]), ids, z3, q)
        seen.append(float(cam.output[0, 0, 0]))
    # refresh at steps 5, 10, 15 -> frames 2, 3, 4; with latency the previous frame is shown
    expect = [1] * 4 + [2] * 5 + [3] * 5 + [4] if latency == 0 else [1] * 4 + [1] * 5 + [2] * 5 + [3]
    assert seen == expect


def test_partial_refresh_uses_each_envs_own_camera():
    cfg = DepthCameraCfg(enabled=True, width=4, height=4, update_period_steps=2, latency_frames=0, far_m=100.0)
    cam = DepthCamera(cfg, CountingCaster(), 3, torch.device("cpu"), torch.Generator())
    ids, z3, q = torch.arange(3), torch.zeros(3, 3), torch.tensor([[1.0, 0, 0, 0]] * 3)
    cam.reset(ids[1:], ids[1:], z3[1:], q[1:])  # a partial reset: frame 1 for envs 1, 2
    cam.step(torch.tensor([2, 1, 4]), ids, z3, q)  # envs 0 and 2 are due: frame 2
    assert cam.output[:, 0, 0].tolist() == [2.0, 1.0, 2.0]


def test_student_env_survives_falls_and_resets():
    env = _student_env(n=4)
    done_any = False
    for _ in range(80):  # zero actions: robots fall and reset at different steps
        _, _, done, _ = env.step(torch.zeros(4, 6))
        done_any |= bool(done.any())
    assert done_any
    env.close()


def test_student_group_and_history():
    env = _student_env(n=2, history_length=3)
    obs = env.get_observations()
    assert obs["depth"].shape == (2, 1, 16, 24)
    assert obs["depth"].min() >= -0.5 and obs["depth"].max() <= 0.5
    first = env.step(torch.zeros(2, 6))[0]
    second = env.step(torch.zeros(2, 6))[0]
    h = second["proprio_history"]
    assert h.shape == (2, 3, 29)
    torch.testing.assert_close(h[:, -1], second["policy"])
    torch.testing.assert_close(h[:, -2], first["policy"])
    env.close()


def test_bad_camera_values():
    with pytest.raises(ValueError, match="width must be an integer in \\[4, 1024\\], got 2"):
        validate_depth_cfg(DepthCameraCfg(width=2))
    with pytest.raises(ValueError, match="FOV must be in \\[10, 170\\] deg, got 200"):
        validate_depth_cfg(DepthCameraCfg(hfov_deg=200.0, randomize=False))
    with pytest.raises(ValueError, match="mount_pos_m \\(0.0, 0.0, 0.1\\) lies inside the robot's base"):
        validate_depth_cfg(DepthCameraCfg(mount_pos_m=(0.0, 0.0, 0.1)))


def test_camera_inside_a_body_warns():
    from vmts.terrain.mesh import box_triangles

    box = box_triangles(np.array([[0.1, 0.0, 0.6, 0.01, 0.01, 0.01]]))  # a 2 cm cube around the camera
    caster = MeshRaycaster([(box[0].astype(np.float32), box[1])], "cpu", num_threads=1)
    cfg = DepthCameraCfg(enabled=True, width=8, height=6, randomize=False, mount_pos_m=(0.1, 0.0, -0.06))
    cam = DepthCamera(cfg, caster, 1, torch.device("cpu"), torch.Generator())
    ids = torch.tensor([0])
    with pytest.warns(RuntimeWarning, match="at ~0 m: the camera \\(mount \\(0.1"):
        cam.reset(ids, ids, torch.tensor([[0.0, 0.0, 0.66]]), torch.tensor([[1.0, 0, 0, 0]]))


def test_cuda_requested_without_cuda_warns():
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("a CUDA device exists here")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert resolve_device("cuda:0") == "cpu"
    assert any("'cuda:0' asked for but no CUDA device exists" in str(w.message) for w in caught)


def test_legs_in_the_image_match_mj_ray():
    cfg = EnvCfg(num_envs=1, nthread=1, seed=0)
    cfg.depth_camera.enabled = True
    cfg.depth_camera.include_legs = True
    cfg.depth_camera.randomize = False
    cfg.depth_camera.noise_std_m = 0.0
    cfg.depth_camera.width, cfg.depth_camera.height = 32, 20
    env = LocomotionEnv(cfg)
    joints = torch.tensor([[0.0, -0.9, 0.6, 0.0, 0.9, -0.6]])  # hips swung forward, knees bent: legs in view
    qpos = torch.cat([torch.tensor([[0.0, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0]]), joints], dim=1)
    env.sim.set_root_and_joints(torch.tensor([0]), qpos, torch.zeros(1, 12))
    # MuJoCo evaluates sensors before integrating, so leg poses are one 5 ms substep older than qpos:
    # without gravity and at rest, nothing moves and the two instants coincide.
    env.sim.model_of(0).opt.gravity[:] = 0.0
    state = env.sim.step(joints)
    cam = env.camera
    base_pos, base_quat = state.qpos[:, :3], state.qpos[:, 3:7]
    depth = cam.capture(torch.tensor([0]), base_pos, base_quat, None, (state.leg_pos_w, state.leg_axis_w))[0]
    pos, rot = (t[0].double().numpy() for t in cam.pose(base_pos, base_quat))
    m, data, c = env.sim.model_of(0), env.sim.data_of(0), cam.cfg
    size = (c.width, c.height)
    ref, hit = mj_ray_depth(m, data, pos, rot, float(cam.focal_px[0]), size, c.far_m, cam.max_range_m, TERRAIN_AND_LEGS)
    np.testing.assert_allclose(depth.flatten().double().numpy(), ref, atol=1e-3)
    leg_pixels = int(sum(g >= 0 and m.geom_group[g] != 0 for g in hit))  # group 0: terrain
    assert leg_pixels > 10  # the legs really are in the image
    env.close()


def test_noise_is_drawn_once_per_frame():
    """The image is identical between two refreshes and noisy anew at each refresh."""
    cfg = DepthCameraCfg(
        enabled=True, width=4, height=4, update_period_steps=3, latency_frames=0, far_m=100.0, noise_std_m=0.05
    )
    cam = DepthCamera(cfg, CountingCaster(), 1, torch.device("cpu"), torch.Generator().manual_seed(0))
    ids, z3, q = torch.tensor([0]), torch.zeros(1, 3), torch.tensor([[1.0, 0, 0, 0]])
    cam.reset(ids, ids, z3, q)
    images = []
    for step in range(1, 7):
        cam.step(torch.tensor([step]), ids, z3, q)
        images.append(cam.observation())
    assert torch.equal(images[0], images[1])  # steps 1, 2 hold the reset frame
    assert not torch.equal(images[1], images[2])  # step 3 refreshes
    assert torch.equal(images[2], images[3]) and torch.equal(images[3], images[4])
    # the noise has the configured size (normalised by the clip range)
    cam.cfg.noise_std_m = 0.0
    noise = (images[5] - cam._to_image(cam.output)) * (cfg.far_m - cfg.near_m)
    assert 0.005 < noise.std().item() < 0.2
    images[5] += 1.0  # the observation is a copy: the camera's image is untouched
    assert not torch.equal(images[5], cam.observation())


def test_frames_stack_the_last_images_oldest_first():
    """With frames = 2 the observation holds the previous and the current image; a reset repeats its frame."""
    cfg = DepthCameraCfg(
        enabled=True, width=4, height=4, update_period_steps=2, latency_frames=0, far_m=100.0, noise_std_m=0.0, frames=2
    )
    cam = DepthCamera(cfg, CountingCaster(), 1, torch.device("cpu"), torch.Generator())
    ids, z3, q = torch.tensor([0]), torch.zeros(1, 3), torch.tensor([[1.0, 0, 0, 0]])
    cam.reset(ids, ids, z3, q)  # frame 1
    to_m = cfg.far_m - cfg.near_m

    def frames() -> list[float]:
        return [round((float(v) + 0.5) * to_m, 4) for v in cam.observation()[0, :, 0, 0]]

    assert cam.observation().shape == (1, 2, 4, 4) and frames() == [1.0, 1.0]
    cam.step(torch.tensor([1]), ids, z3, q)  # not due
    assert frames() == [1.0, 1.0]
    cam.step(torch.tensor([2]), ids, z3, q)  # frame 2
    assert frames() == [1.0, 2.0]
    cam.step(torch.tensor([4]), ids, z3, q)  # frame 3
    assert frames() == [2.0, 3.0]
    with pytest.raises(ValueError, match=r"frames must be an integer in \[1, 8\], got 0"):
        validate_depth_cfg(DepthCameraCfg(frames=0))


def test_action_strip_draws_frames_actions_and_feet():
    from vmts.evaluation.depth_video import action_strip

    frames = [np.full((30, 40, 3), 50 * k, np.uint8) for k in range(4)]
    image = action_strip(frames, [0.0, 0.1, 0.2, 0.3], 0.02, [[0.1] * 6] * 20, [[0.01, 0.02]] * 20, "title")
    barred = action_strip(frames, [0.0, 0.1, 0.2, 0.3], 0.02, [[0.1] * 6] * 20, [[0.01, 0.02]] * 20, "t", (0.4, 0.9))
    assert barred.shape == image.shape and not np.array_equal(barred, image)  # the colour bar is drawn
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8
    assert image.shape[0] > 300 and image.shape[1] > 600


def test_depth_colour_scale_spans_what_the_camera_saw():
    """The scale is the 1st-99th percentile of the returns (misses at far_m left out), at least 5 cm."""
    from vmts.evaluation.depth_video import colorize_depth, depth_range_m

    seen = np.arange(1, 102, dtype=float).reshape(1, 101) / 100  # 0.01 .. 1.01 m
    frame = np.concatenate([seen, np.full((1, 50), 2.0)], axis=1)  # 50 misses read as far_m = 2
    lo, hi = depth_range_m([frame], far_m=2.0)
    assert lo == pytest.approx(0.02) and hi == pytest.approx(1.00)
    assert depth_range_m([np.full((2, 2), 2.0)], far_m=2.0) == (0.0, 2.0)  # nothing seen: the full range
    assert depth_range_m([np.full((2, 2), 0.5)], far_m=2.0) == pytest.approx((0.5, 0.55))
    img = colorize_depth(np.array([[0.0, 0.5, 1.0, 3.0]]), 0.0, 1.0, height=2)
    assert img.shape == (2, 8, 3) and img.dtype == np.uint8  # scaled by 2 in both directions
    brightness = img[0, ::2].astype(int).sum(axis=1)
    assert brightness[0] > brightness[1] > brightness[2] == brightness[3]  # near bright; beyond far = far


def test_flat_ground_ablation_shows_the_plane_under_the_base():
    """--depth flat: on the plane tile the image is the real one; on stairs it differs; legs stay in view."""
    from vmts.evaluation.evaluate import show_flat_ground

    env = _student_env(n=7, noise_std_m=0.0)
    env.place_on_level(3)
    types = [env.terrain.type_names[int(t)] for t in env.terrain.terrain_type()]
    real = env.camera.observation().clone()
    show_flat_ground(env)
    flat = env.camera.observation()
    plane, stairs = types.index("plane"), types.index("stairs_up")
    assert (flat[plane] - real[plane]).abs().max() < 1e-4
    assert (flat[stairs] - real[stairs]).abs().max() > 0.01
    # the plane is at the ground under the base: the bottom rows (ground in front of the feet) agree
    # with a plane through the spawn platform, which every tile has
    for i in range(7):
        assert (flat[i, 0, -1] - real[plane, 0, -1]).abs().max() < 0.05
    env.close()


# ---------------------------------------------------------------- what a real D435i adds
def test_edge_pixels_mark_both_sides_of_a_step():
    from vmts.sensors.depth_artifacts import edge_pixels

    d = torch.tensor([[[1.0, 1.0, 2.0], [1.0, 1.05, 2.0], [1.0, 1.0, 1.0]]])
    # steps > 0.1 m: (0,1)-(0,2), (1,1)-(1,2) across, (1,2)-(2,2) down; 1.05 beside 1.0 is no edge
    expected = torch.tensor([[[0, 1, 1], [0, 1, 1], [0, 0, 1]]], dtype=torch.bool)
    assert torch.equal(edge_pixels(d, 0.1), expected)


def test_no_return_pixels_holes_and_blank_frames():
    from vmts.sensors.depth_artifacts import DepthArtifactsCfg, depth_noise_std, no_return_mask

    g, d = torch.Generator().manual_seed(0), torch.ones(400, 10, 12)
    assert not no_return_mask(d, DepthArtifactsCfg(), g).any()
    assert no_return_mask(d, DepthArtifactsCfg(blank_frame_prob=1.0), g).all()
    share = no_return_mask(d, DepthArtifactsCfg(invalid_pixel_prob=0.1), g).float().mean().item()
    assert 0.09 < share < 0.11
    holes = no_return_mask(d, DepthArtifactsCfg(holes_per_frame=1, hole_size_px=(3, 3)), g)
    counts = holes.sum(dim=(1, 2))
    assert set(counts.tolist()) == {0, 9}  # a 3 x 3 hole, or none
    assert 0.4 < (counts == 9).float().mean().item() < 0.6  # each hole is there with probability 1/2
    rows, cols = holes[counts == 9].any(dim=2), holes[counts == 9].any(dim=1)
    assert (rows.sum(dim=1) == 3).all() and (cols.sum(dim=1) == 3).all()  # contiguous, inside the frame
    std = depth_noise_std(torch.tensor([0.0, 1.0, 2.0]), 0.01, DepthArtifactsCfg(noise_std_per_m2=0.01))
    assert torch.allclose(std, torch.tensor([0.01, 0.02, 0.05]))


def _every_step_camera(artifacts, n: int) -> DepthCamera:
    """A 4 x 4 camera of n envs, 100 m far, no noise, a new frame every step without latency (CountingCaster)."""
    cfg = DepthCameraCfg(
        enabled=True,
        width=4,
        height=4,
        far_m=100.0,
        noise_std_m=0.0,
        latency_frames=0,
        update_period_steps=1,
        artifacts=artifacts,
    )
    return DepthCamera(cfg, CountingCaster(), n, torch.device("cpu"), torch.Generator().manual_seed(0))


def test_a_camera_with_artifacts_shows_no_return_as_far_and_drops_frames():
    from vmts.sensors.depth_artifacts import DepthArtifactsCfg

    blank = DepthArtifactsCfg(blank_frame_prob=1.0)
    cfg = DepthCameraCfg(enabled=True, width=4, height=4, far_m=100.0, noise_std_m=0.0, artifacts=blank)
    cam = DepthCamera(cfg, CountingCaster(), 2, torch.device("cpu"), torch.Generator().manual_seed(0))
    ids, z3, q = torch.tensor([0, 1]), torch.zeros(2, 3), torch.tensor([[1.0, 0, 0, 0]] * 2)
    cam.reset(ids, ids, z3, q)
    assert torch.equal(cam.observation(), torch.full((2, 1, 4, 4), 0.5))  # far_m, normalised
    cam = _every_step_camera(DepthArtifactsCfg(dropped_frame_prob=1.0), 2)
    cam.reset(ids, ids, z3, q)
    first = cam.observation()
    for step in range(1, 4):
        cam.step(torch.tensor([step, step]), ids, z3, q)
    assert torch.equal(cam.observation(), first)  # every frame lost: the policy keeps its first image
    with pytest.raises(ValueError, match=r"artifacts.blank_frame_prob must be a probability in \[0, 1\], got 1.5"):
        validate_depth_cfg(DepthCameraCfg(enabled=True, artifacts=DepthArtifactsCfg(blank_frame_prob=1.5)))


def test_blank_stretches_last_the_frames_drawn_and_end_at_a_reset():
    from vmts.sensors.depth_artifacts import BlankStretches, DepthArtifactsCfg

    ids, g = torch.arange(3), torch.Generator().manual_seed(0)
    assert BlankStretches(DepthArtifactsCfg(), 3, torch.device("cpu"), g).advance(ids) is None  # off: no draw
    always = BlankStretches(DepthArtifactsCfg(blank_frame_prob=1.0, blank_frames=(4, 4)), 3, torch.device("cpu"), g)
    seen = [always.advance(ids).tolist() for _ in range(4)]
    assert seen == [[True] * 3] * 4 and always.left.tolist() == [0, 0, 0]  # one stretch of 4 frames, all blank
    always.advance(ids)
    always.reset(torch.tensor([1]))
    assert always.left.tolist() == [3, 0, 3]
    # p = 0.05, 1-10 frames: stretches start at ~1 in 20 of the working frames, ~5.5 frames each
    cfg = DepthArtifactsCfg(blank_frame_prob=0.05, blank_frames=(1, 10))
    runs = BlankStretches(cfg, 2000, torch.device("cpu"), torch.Generator().manual_seed(1))
    blank = torch.stack([runs.advance(torch.arange(2000)) for _ in range(200)])  # [frames, envs]
    share = blank.float().mean().item()
    assert abs(share - 0.05 * 5.5 / (1 + 0.05 * 5.5)) < 0.01
    starts = (blank[1:] & ~blank[:-1]).sum().item()
    lengths = blank.sum().item() / (starts + blank[0].sum().item())
    assert 5.0 < lengths < 6.0


def test_a_blank_stretch_reaches_the_policy_as_far_frames():
    from vmts.sensors.depth_artifacts import DepthArtifactsCfg

    art = DepthArtifactsCfg(blank_frame_prob=1.0, blank_frames=(2, 2))
    cam = _every_step_camera(art, 1)
    ids, z3, q = torch.tensor([0]), torch.zeros(1, 3), torch.tensor([[1.0, 0, 0, 0]])
    cam.reset(ids, ids, z3, q)  # the stretch's first frame
    assert torch.equal(cam.observation(), torch.full((1, 1, 4, 4), 0.5))
    cam.step(torch.tensor([1]), ids, z3, q)  # its second
    assert torch.equal(cam.observation(), torch.full((1, 1, 4, 4), 0.5))
    art.blank_frame_prob = 0.0  # no new stretch: the next frame is the caster's third render, 3 m
    cam.blank.cfg = art
    cam.step(torch.tensor([2]), ids, z3, q)
    assert torch.allclose(cam.observation(), torch.full((1, 1, 4, 4), 3.0 / 100.0 - 0.5))
    with pytest.raises(ValueError, match=r"artifacts.blank_frames must be integers 1 <= low <= high, got \(3, 2\)"):
        validate_depth_cfg(DepthCameraCfg(enabled=True, artifacts=DepthArtifactsCfg(blank_frames=(3, 2))))

import mujoco
import numpy as np
import pytest

from vmts.robots import JOINT_NAMES, P1, robot_xml
from vmts.sim import build_scene
from vmts.terrain import FlatTerrain


@pytest.fixture(scope="module")
def model():
    return build_scene(FlatTerrain())


def test_total_mass(model):
    # LimX's 18.838 kg with the right foot of its xacro (0.197 kg, not its URDF's 0.176): 18.859
    assert abs(model.body_subtreemass[1] - 18.859) < 1e-3
    assert abs(model.body_subtreemass[1] - P1.total_mass_kg) < 0.1


def test_joint_order_and_limits(model):
    names = [model.joint(i).name for i in range(1, model.njnt)]
    assert tuple(names) == JOINT_NAMES
    assert [model.actuator(i).name for i in range(model.nu)] == list(JOINT_NAMES)
    np.testing.assert_allclose(model.actuator_forcerange, [[-80, 80]] * 6)
    np.testing.assert_allclose(model.jnt_range[1], [-0.38397, 1.39626])
    np.testing.assert_allclose(model.jnt_range[4], [-1.39626, 0.38397])
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 40.0)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1:3], [[-40.0, -2.0]] * 6)


def test_zero_pose_height(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    foot = data.site("foot_L").xpos
    # base origin over the sole: 0.08725 + 2 x 0.25981 + 0.032 = 0.639 m
    assert abs((data.qpos[2] - foot[2] + 0.032) - P1.zero_pose_base_height_m) < 2e-3


def test_camera_site(model):
    np.testing.assert_allclose(model.site("d435i").pos, P1.camera_pos_m)


def test_unknown_robot():
    with pytest.raises(ValueError, match="unknown robot 'atlas'"):
        robot_xml("atlas")


def test_legs_are_limx_pf_p441c(model):
    """The joint origins and thigh geoms of LimX's current PF_P441C (p1.xml's header lists the rest)."""
    np.testing.assert_allclose(model.body("abad_L").pos, [0.039, 0.1095, -0.08725])
    np.testing.assert_allclose(model.body("abad_R").pos, [0.039, -0.1005, -0.08725])  # not a mirror image
    np.testing.assert_allclose(model.geom("thigh_L").pos, [-0.10, -0.02, -0.14])
    np.testing.assert_allclose(model.geom("thigh_R").pos, [-0.10, 0.02, -0.14])
    assert abs(model.body("base").mass[0] - 9.577) < 1e-9  # the 0.01 kg IMU link merged in
    robot = model.geom_bodyid > 0
    assert not (model.geom_contype[robot][:, None] & model.geom_conaffinity[robot][None, :]).any()  # no self-collision

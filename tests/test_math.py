import math

import torch

from vmts.rotations import quat_rotate, quat_rotate_inverse, yaw_from_quat, yaw_quat


def test_yaw_rotation_by_hand():
    q = yaw_quat(torch.tensor([math.pi / 2]))
    torch.testing.assert_close(
        quat_rotate(q, torch.tensor([[1.0, 0, 0]])), torch.tensor([[0.0, 1.0, 0]]), atol=1e-6, rtol=0
    )
    torch.testing.assert_close(
        quat_rotate_inverse(q, torch.tensor([[0.0, 1.0, 0]])), torch.tensor([[1.0, 0, 0]]), atol=1e-6, rtol=0
    )
    assert abs(float(yaw_from_quat(q)[0]) - math.pi / 2) < 1e-6


def test_projected_gravity_of_a_pitched_base():
    # pitch +30 deg about y: gravity in the base frame tilts towards +x
    a = math.radians(30)
    q = torch.tensor([[math.cos(a / 2), 0.0, math.sin(a / 2), 0.0]])
    g = quat_rotate_inverse(q, torch.tensor([[0.0, 0.0, -1.0]]))
    torch.testing.assert_close(g, torch.tensor([[math.sin(a), 0.0, -math.cos(a)]]), atol=1e-6, rtol=0)

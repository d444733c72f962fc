import math

import torch

from vmts.envs.gait import gait_phase, gait_reference, phase_observation


def test_phase_wraps_with_period():
    t = torch.tensor([0.0, 0.125, 0.5, 0.875])
    torch.testing.assert_close(gait_phase(t, 0.5), torch.tensor([0.0, 0.25, 0.0, 0.75]))


def test_phase_observation_is_sin_cos():
    obs = phase_observation(torch.tensor([0.25]))
    torch.testing.assert_close(obs, torch.tensor([[1.0, math.cos(math.pi / 2)]]))


def test_reference_contact_alternates_and_swing_height_peaks_mid_swing():
    phase = torch.tensor([0.25, 0.75, 0.0])
    stance, shape = gait_reference(phase)
    # left swings in the first half period (sin >= 0), right in the second
    assert stance.tolist() == [[False, True], [True, False], [False, True]]
    torch.testing.assert_close(shape, torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), atol=1e-6, rtol=0)
    # a quarter into the left swing: 0.5 (1 - cos(4 pi 0.0625)) = 0.5 (1 - cos(pi/4))
    _, s = gait_reference(torch.tensor([0.0625]))
    assert abs(float(s[0, 0]) - 0.5 * (1 - math.cos(math.pi / 4))) < 1e-6

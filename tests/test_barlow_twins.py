"""The Barlow Twins loss against hand-computed 2-D batches."""

import pytest
import torch

from vmts.algorithms.barlow_twins import DEFAULT_LAMBDA, barlow_twins_loss, cross_correlation

CORNERS = torch.tensor([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])  # per dim: mean 0, var 1, uncorrelated


def test_identical_decorrelated_encodings_cost_nothing():
    out = barlow_twins_loss(CORNERS, CORNERS.clone(), eps=0.0)
    torch.testing.assert_close(cross_correlation(CORNERS, CORNERS, eps=0.0), torch.eye(2))
    assert float(out.loss) == pytest.approx(0.0, abs=1e-12)


def test_swapped_dimensions_hand_value():
    # z_b = z_a with its columns swapped: C = [[0, 1], [1, 0]] -> on = (1-0)^2 + (1-0)^2 = 2, off = 1 + 1 = 2
    out = barlow_twins_loss(CORNERS, CORNERS[:, [1, 0]], lambd=0.5, eps=0.0)
    assert float(out.on_diagonal) == pytest.approx(2.0)
    assert float(out.off_diagonal) == pytest.approx(2.0)
    assert float(out.loss) == pytest.approx(2.0 + 0.5 * 2.0)


def test_off_diagonal_term_is_c_ij_squared_not_one_minus_c_ij():
    # B = 2: z_a -> BN [[-1, 1], [1, -1]], z_b -> BN [[-1, 1], [1, -1]], so C = [[1, -1], [-1, 1]]:
    # on = 0; off = (-1)^2 + (-1)^2 = 2, where the paper's printed (1 - C_ij)^2 would give 4 + 4 = 8
    z_a = torch.tensor([[1.0, 2.0], [3.0, 0.0]])
    z_b = torch.tensor([[0.0, 5.0], [2.0, 1.0]])
    torch.testing.assert_close(cross_correlation(z_a, z_b, eps=0.0), torch.tensor([[1.0, -1.0], [-1.0, 1.0]]))
    out = barlow_twins_loss(z_a, z_b, eps=0.0)
    assert float(out.on_diagonal) == pytest.approx(0.0, abs=1e-12)
    assert float(out.off_diagonal) == pytest.approx(2.0)
    assert float(out.loss) == pytest.approx(2.0 * DEFAULT_LAMBDA)


def test_invariant_to_a_per_dimension_affine_rescaling_of_either_input():
    g = torch.Generator().manual_seed(0)
    z_a, z_b = torch.randn(64, 8, generator=g), torch.randn(64, 8, generator=g)
    base = barlow_twins_loss(z_a, z_b, eps=0.0).loss
    scale, shift = torch.rand(8, generator=g) * 10 + 0.1, torch.randn(8, generator=g) * 5
    torch.testing.assert_close(barlow_twins_loss(z_a * scale + shift, z_b, eps=0.0).loss, base)
    torch.testing.assert_close(barlow_twins_loss(z_a, z_b * scale - shift, eps=0.0).loss, base)


def test_gradient_reaches_the_student_encoding():
    z_a = CORNERS[:, [1, 0]].clone().requires_grad_(True)
    barlow_twins_loss(z_a, CORNERS).loss.backward()
    assert z_a.grad is not None and z_a.grad.abs().sum() > 0


@pytest.mark.parametrize(("a", "b"), [((4, 2), (4, 3)), ((4,), (4,)), ((1, 2), (1, 2))])
def test_bad_shapes_are_refused(a, b):
    with pytest.raises(ValueError, match="Barlow Twins needs"):
        barlow_twins_loss(torch.zeros(a), torch.zeros(b))

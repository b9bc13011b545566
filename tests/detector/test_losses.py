from __future__ import annotations

import math

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.boxdist import decode_boxes  # noqa: E402
from probyolox.losses import energy_score_loss, sample_iou_loss  # noqa: E402

F64 = torch.float64


def test_energy_score_of_a_point_mass_is_the_distance() -> None:
    mu = torch.tensor([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 2.0, 0.0]], dtype=F64)
    target = torch.tensor([[3.0, 4.0, 0.0, 0.0], [1.0, 2.0, 2.0, 1.0]], dtype=F64)
    tiny = torch.full_like(mu, -80.0)
    loss = energy_score_loss(mu, tiny, target, num_samples=10, generator=torch.Generator())
    torch.testing.assert_close(loss, torch.tensor([5.0, 1.0], dtype=F64))  # |(3, 4)| = 5
    l1 = energy_score_loss(mu, tiny, target, num_samples=10, norm="l1", generator=torch.Generator())
    torch.testing.assert_close(l1, torch.tensor([7.0, 1.0], dtype=F64))


def test_energy_score_is_proper() -> None:
    """Targets drawn from N(0, 1): the expected score is lowest for sigma = 1."""
    generator = torch.Generator().manual_seed(0)
    targets = torch.randn((4000, 4), generator=generator, dtype=F64)
    mu = torch.zeros_like(targets)
    scores = {}
    for sigma in (0.5, 1.0, 2.0):
        logvar = torch.full_like(mu, 2 * math.log(sigma))
        loss = energy_score_loss(mu, logvar, targets, num_samples=64, generator=generator)
        scores[sigma] = float(loss.mean())
    assert scores[1.0] < scores[0.5] and scores[1.0] < scores[2.0]


def test_gradients_reach_mean_and_variance() -> None:
    mu = torch.zeros((3, 4), dtype=F64, requires_grad=True)
    logvar = torch.full((3, 4), -1.0, dtype=F64, requires_grad=True)
    target = torch.ones((3, 4), dtype=F64)
    energy_score_loss(
        mu, logvar, target, num_samples=32, generator=torch.Generator().manual_seed(1)
    ).sum().backward()
    assert (mu.grad < 0).all()  # moving towards the target lowers the loss
    assert logvar.grad.abs().sum() > 0


def test_sample_iou_point_mass_and_shape() -> None:
    mu = torch.tensor([[0.0, 0.0, math.log(2.0), math.log(2.0)]], dtype=F64)
    grids = torch.tensor([[5.0, 5.0]], dtype=F64)
    strides = torch.tensor([8.0], dtype=F64)
    box = decode_boxes(mu, grids, strides)
    tiny = torch.full_like(mu, -80.0)
    loss = sample_iou_loss(mu, tiny, box, grids, strides, num_samples=8)
    torch.testing.assert_close(loss, torch.zeros(1, dtype=F64), atol=1e-9, rtol=0)
    half = box.clone()
    half[:, 2] = (box[:, 0] + box[:, 2]) / 2  # IoU 0.5 with the prediction
    torch.testing.assert_close(
        sample_iou_loss(mu, tiny, half, grids, strides, num_samples=8),
        torch.tensor([0.5], dtype=F64),
    )
    torch.testing.assert_close(
        sample_iou_loss(mu, tiny, half, grids, strides, num_samples=8, iou_power=2),
        torch.tensor([0.75], dtype=F64),
    )


@pytest.mark.parametrize("logvar_value", [9.21, 20.0, 60.0])
def test_sample_iou_is_finite_for_huge_float32_variances(logvar_value) -> None:
    # exp(0.5 * 9.21) = 100 standard deviations of dw: unclamped samples overflow exp()
    mu = torch.zeros((3, 4), requires_grad=True)
    logvar = torch.full((3, 4), logvar_value, requires_grad=True)
    grids = torch.tensor([[5.0, 5.0], [1.0, 2.0], [30.0, 7.0]])
    strides = torch.tensor([8.0, 16.0, 32.0])
    target = decode_boxes(torch.zeros((3, 4)), grids, strides)
    loss = sample_iou_loss(mu, logvar, target, grids, strides, num_samples=200,
                           generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(loss).all()
    assert (loss >= -0.5).all() and (loss <= 1.0).all()  # the energy score of 1 - IoU
    loss.sum().backward()
    assert torch.isfinite(mu.grad).all() and torch.isfinite(logvar.grad).all()


def test_loss_errors() -> None:
    mu = torch.zeros((2, 4))
    with pytest.raises(ValueError, match="num_samples must be >= 2"):
        energy_score_loss(mu, mu, mu, num_samples=1)
    with pytest.raises(ValueError, match="target must have shape"):
        energy_score_loss(mu, mu, mu[:1])
    with pytest.raises(ValueError, match="norm must be"):
        energy_score_loss(mu, mu, mu, norm="l3")
    with pytest.raises(ValueError, match=r"mu and logvar must both have shape \(N, 4\)"):
        energy_score_loss(mu, mu[:, :2], mu)

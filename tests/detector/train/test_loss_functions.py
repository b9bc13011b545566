"""Energy Score, Sample-IoU and Gaussian NLL: golden values, unbiasedness, gradients."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.boxdist import decode_boxes  # noqa: E402
from probyolox.losses import energy_score_loss, sample_iou_loss  # noqa: E402
from probyolox.train.loss import (  # noqa: E402
    encode_deltas,
    energy_score_from_samples,
    gaussian_nll,
    noise_seed,
    reparameterize,
    sample_iou_from_samples,
    standard_normal_draws,
)

F64 = torch.float64
EXTREME_LOGVARS = (-9.21, 9.21, -20.0, 20.0)  # the head's clamp, and beyond it


def crps_normal(mu: float, sigma: float, y: float) -> float:
    """Closed-form CRPS = 1-D energy score of N(mu, sigma^2) at y (Gneiting & Raftery 2007).

    sigma * (z (2 Phi(z) - 1) + 2 phi(z) - 1 / sqrt(pi)),  z = (y - mu) / sigma.
    """
    z = (y - mu) / sigma
    phi = math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    big_phi = 0.5 * (1 + math.erf(z / math.sqrt(2)))
    return sigma * (z * (2 * big_phi - 1) + 2 * phi - 1 / math.sqrt(math.pi))


def test_crps_closed_form_golden() -> None:
    # at the mean: sigma * (2 / sqrt(2 pi) - 1 / sqrt(pi)) = 0.2336949 sigma
    assert crps_normal(0.0, 1.0, 0.0) == pytest.approx(0.2336949, abs=1e-7)


@pytest.mark.parametrize("num_samples", [2, 8])
@pytest.mark.parametrize(("mu", "sigma", "y"), [(0.0, 1.0, 0.0), (0.3, 0.5, 1.4), (2.0, 2.0, -1.0)])
def test_energy_score_is_unbiased_in_1d(
    num_samples: int, mu: float, sigma: float, y: float
) -> None:
    """Mean of many independent M-sample estimates = the closed form (even for M = 2)."""
    reps = 200_000
    gen = torch.Generator().manual_seed(1)
    eps = torch.randn((reps, num_samples, 1), generator=gen, dtype=F64)
    z = mu + sigma * eps
    est = energy_score_from_samples(z, torch.full((reps, 1), y, dtype=F64))
    mean, se = float(est.mean()), float(est.std()) / math.sqrt(reps)
    assert abs(mean - crps_normal(mu, sigma, y)) < 4 * se + 1e-12


def test_l1_energy_score_is_the_sum_of_per_coordinate_crps() -> None:
    """The released L1 form in 4-D: E|Z - y|_1 - E|Z - Z'|_1 / 2 = sum of the 1-D CRPS."""
    mu = torch.tensor([0.1, -0.2, 0.3, 0.0], dtype=F64)
    sigma = torch.tensor([0.1, 0.2, 0.05, 0.3], dtype=F64)
    y = torch.tensor([0.0, 0.1, 0.35, -0.4], dtype=F64)
    reps, m = 100_000, 4
    eps = torch.randn((reps, m, 4), generator=torch.Generator().manual_seed(2), dtype=F64)
    est = energy_score_from_samples(mu + sigma * eps, y.expand(reps, 4), norm="l1")
    expected = sum(
        crps_normal(float(a), float(s), float(b)) for a, s, b in zip(mu, sigma, y, strict=True)
    )
    se = float(est.std()) / math.sqrt(reps)
    assert abs(float(est.mean()) - expected) < 4 * se


def test_energy_score_of_a_point_mass_is_the_distance() -> None:
    z = torch.tensor([[3.0, 4.0, 0.0, 0.0]], dtype=F64).expand(1, 5, 4).contiguous()
    target = torch.zeros((1, 4), dtype=F64)
    assert energy_score_from_samples(z, target).tolist() == [5.0]  # |(3, 4)| = 5
    assert energy_score_from_samples(z, target, norm="l1").tolist() == [7.0]


def test_matches_probyolox_losses_on_the_same_draws() -> None:
    """Same generator state -> the same numbers as probyolox.losses (both norms, both powers)."""
    n, m = 6, 64
    gen = torch.Generator().manual_seed(3)
    mu = torch.randn((n, 4), generator=gen, dtype=F64) * 0.3
    logvar = torch.randn((n, 4), generator=gen, dtype=F64) - 3.0
    target = torch.randn((n, 4), generator=gen, dtype=F64) * 0.3
    grids = torch.randint(0, 20, (n, 2), generator=gen).to(F64)
    strides = torch.tensor([8.0, 16, 32, 8, 16, 32], dtype=F64)
    boxes = decode_boxes(target, grids, strides)
    eps = torch.randn((n, m, 4), generator=torch.Generator().manual_seed(9), dtype=F64)
    samples = reparameterize(mu, logvar, eps)
    for norm in ("l2", "l1"):
        ours = energy_score_from_samples(samples, target, norm=norm)
        theirs = energy_score_loss(
            mu, logvar, target, num_samples=m, norm=norm, generator=torch.Generator().manual_seed(9)
        )
        torch.testing.assert_close(ours, theirs)
    for power in (1, 2):
        ours = sample_iou_from_samples(samples, boxes, grids, strides, iou_power=power)
        theirs = sample_iou_loss(
            mu, logvar, boxes, grids, strides, num_samples=m, iou_power=power,
            generator=torch.Generator().manual_seed(9),
        )  # fmt: skip
        torch.testing.assert_close(ours, theirs)


def test_sample_iou_golden() -> None:
    mu = torch.tensor([[0.0, 0.0, math.log(2.0), math.log(2.0)]], dtype=F64)
    grids = torch.tensor([[5.0, 5.0]], dtype=F64)
    strides = torch.tensor([8.0], dtype=F64)
    box = decode_boxes(mu, grids, strides)
    point = mu[:, None].expand(1, 4, 4)  # four identical samples: a point mass
    assert sample_iou_from_samples(point, box, grids, strides).tolist() == [0.0]
    half = box.clone()
    half[:, 2] = (box[:, 0] + box[:, 2]) / 2  # IoU 1/2 with the prediction
    assert sample_iou_from_samples(point, half, grids, strides).tolist() == [0.5]
    assert sample_iou_from_samples(point, half, grids, strides, iou_power=2).tolist() == [0.75]


def test_gaussian_nll_matches_torch_distributions() -> None:
    gen = torch.Generator().manual_seed(4)
    mu, t = (
        torch.randn((5, 4), generator=gen, dtype=F64),
        torch.randn((5, 4), generator=gen, dtype=F64),
    )
    logvar = torch.randn((5, 4), generator=gen, dtype=F64)
    expected = -torch.distributions.Normal(mu, torch.exp(0.5 * logvar)).log_prob(t).sum(-1)
    torch.testing.assert_close(gaussian_nll(mu, logvar, t), expected)


def test_encode_is_the_inverse_of_decode() -> None:
    gen = torch.Generator().manual_seed(5)
    deltas = torch.randn((7, 4), generator=gen, dtype=F64)
    grids = torch.randint(0, 40, (7, 2), generator=gen).to(F64)
    strides = torch.full((7,), 16.0, dtype=F64)
    boxes = decode_boxes(deltas, grids, strides)
    torch.testing.assert_close(encode_deltas(boxes, grids, strides), deltas)


@pytest.mark.parametrize("logvar_value", EXTREME_LOGVARS)
@pytest.mark.parametrize("which", ["es_l2", "es_l1", "siou_1", "siou_2", "nll"])
def test_losses_finite_and_differentiable_for_extreme_logvars(
    which: str, logvar_value: float
) -> None:
    """float32 (training precision): loss and both gradients finite; some gradient nonzero."""
    n, m = 5, 32
    mu = torch.tensor([[0.2, -0.1, 0.5, 1.0]] * n, requires_grad=True)
    logvar = torch.full((n, 4), logvar_value, requires_grad=True)
    target = torch.tensor([[0.0, 0.0, 0.4, 1.2]] * n)
    grids = torch.tensor([[10.0, 12.0]] * n)
    strides = torch.tensor([8.0, 16, 32, 8, 16])
    eps = standard_normal_draws([n], m, [noise_seed(0, 0, 0)])
    samples = reparameterize(mu, logvar, eps)
    if which.startswith("es"):
        loss = energy_score_from_samples(samples, target, norm=which[-2:])
    elif which.startswith("siou"):
        boxes = decode_boxes(target, grids, strides)
        loss = sample_iou_from_samples(samples, boxes, grids, strides, iou_power=int(which[-1]))
    else:
        loss = gaussian_nll(mu, logvar, target)
    assert torch.isfinite(loss).all()
    loss.sum().backward()
    assert torch.isfinite(mu.grad).all() and torch.isfinite(logvar.grad).all()
    # Sample-IoU is bounded: far too wide a distribution has IoU 0 everywhere and a zero
    # gradient (the Energy Score term still shrinks it); everything else must pull
    if not (which.startswith("siou") and logvar_value > 0):
        assert (mu.grad.abs().sum() + logvar.grad.abs().sum()) > 0


def test_standard_normal_draws_depend_only_on_the_seed() -> None:
    a = standard_normal_draws([2, 3], 5, [11, 12])
    b = standard_normal_draws([3], 5, [12])
    torch.testing.assert_close(a[2:], b)  # the second group does not see the first
    assert standard_normal_draws([0, 0], 5, [1, 2]).shape == (0, 5, 4)
    with pytest.raises(ValueError, match="got 1 counts for 2 seeds"):
        standard_normal_draws([1], 5, [1, 2])


def test_noise_seed_is_a_63_bit_hash() -> None:
    seeds = {noise_seed(0, it, i) for it in range(20) for i in range(20)}
    assert len(seeds) == 400 and all(0 <= s < 2**63 for s in seeds)
    assert np.int64(noise_seed(7, 1, 2)) == noise_seed(7, 1, 2)


def test_loss_function_errors() -> None:
    z = torch.zeros((2, 3, 4))
    with pytest.raises(ValueError, match=r"samples must have shape \(N, M >= 2, D\)"):
        energy_score_from_samples(z[:, :1], torch.zeros((2, 4)))
    with pytest.raises(ValueError, match="target must have shape"):
        energy_score_from_samples(z, torch.zeros((2, 3)))
    with pytest.raises(ValueError, match="norm must be"):
        energy_score_from_samples(z, torch.zeros((2, 4)), norm="l3")
    with pytest.raises(ValueError, match="iou_power must be >= 1"):
        sample_iou_from_samples(
            z, torch.zeros((2, 4)), torch.zeros((2, 2)), torch.ones(2), iou_power=0
        )

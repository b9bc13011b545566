from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.boxdist import (  # noqa: E402
    box_moments_closed_form,
    box_moments_monte_carlo,
    decode_boxes,
)

F64 = torch.float64


def _candidates() -> tuple:
    rng = np.random.default_rng(20240213)
    n = 6
    reg = torch.tensor(rng.uniform(-1.0, 1.0, (n, 4)), dtype=F64)
    reg[:, 2:] += torch.tensor([[1.0], [2.0], [0.5], [1.5], [2.5], [0.0]], dtype=F64)
    logvar = torch.tensor(rng.uniform(-4.0, -0.5, (n, 4)), dtype=F64)
    grids = torch.tensor(rng.integers(0, 50, (n, 2)), dtype=F64)
    strides = torch.tensor([8.0, 16.0, 32.0, 8.0, 16.0, 32.0], dtype=F64)
    return reg, logvar, grids, strides


def test_closed_form_golden() -> None:
    # one anchor: cell (2, 3), stride 8, deltas (0.5, -0.5, ln 2, 0), variances (0.01, 0.04,
    # 0.09, 0.16)
    reg = torch.tensor([0.5, -0.5, math.log(2.0), 0.0], dtype=F64)
    var = torch.tensor([0.01, 0.04, 0.09, 0.16], dtype=F64)
    mean, cov = box_moments_closed_form(
        reg, var.log(), torch.tensor([2.0, 3.0], dtype=F64), torch.tensor(8.0, dtype=F64)
    )
    cx, cy = 2.5 * 8, 2.5 * 8  # (gx + dx) s, (gy + dy) s
    ew = 8 * 2 * math.exp(0.09 / 2)  # s exp(dw + v/2)
    eh = 8 * 1 * math.exp(0.16 / 2)
    assert mean.tolist() == pytest.approx([cx - ew / 2, cy - eh / 2, cx + ew / 2, cy + eh / 2])
    vcx, vcy = 64 * 0.01, 64 * 0.04
    vw = 64 * (math.exp(0.09) - 1) * math.exp(2 * math.log(2) + 0.09)
    vh = 64 * (math.exp(0.16) - 1) * math.exp(0.16)
    expected = [
        [vcx + vw / 4, 0, vcx - vw / 4, 0],
        [0, vcy + vh / 4, 0, vcy - vh / 4],
        [vcx - vw / 4, 0, vcx + vw / 4, 0],
        [0, vcy - vh / 4, 0, vcy + vh / 4],
    ]
    np.testing.assert_allclose(cov.numpy(), expected, rtol=1e-12, atol=1e-12)


def test_zero_variance_is_the_official_decode() -> None:
    reg, _, grids, strides = _candidates()
    mean, cov = box_moments_closed_form(reg, torch.full_like(reg, -200.0), grids, strides)
    torch.testing.assert_close(mean, decode_boxes(reg, grids, strides))
    assert cov.abs().max() < 1e-60


def test_closed_form_is_symmetric_positive_definite() -> None:
    reg, logvar, grids, strides = _candidates()
    _, cov = box_moments_closed_form(reg, logvar, grids, strides)
    assert torch.equal(cov, cov.transpose(1, 2))
    assert torch.linalg.eigvalsh(cov).min() > 0


def test_closed_form_agrees_with_monte_carlo_within_its_error() -> None:
    """K independent Monte-Carlo estimates; the closed form lies within 5 standard errors."""
    reg, logvar, grids, strides = _candidates()
    cf_mean, cf_cov = box_moments_closed_form(reg, logvar, grids, strides)
    replicates, samples = 20, 10_000
    generator = torch.Generator().manual_seed(7)
    means, covs = [], []
    for _ in range(replicates):
        m, c = box_moments_monte_carlo(
            reg, logvar, grids, strides, num_samples=samples, generator=generator
        )
        means.append(m)
        covs.append(c)
    for estimates, exact in ((torch.stack(means), cf_mean), (torch.stack(covs), cf_cov)):
        grand = estimates.mean(0)
        stderr = estimates.std(0) / math.sqrt(replicates)
        assert ((grand - exact).abs() <= 5 * stderr + 1e-9).all()
    # and tight in relative terms: 200k samples per box
    rel = torch.linalg.matrix_norm(torch.stack(covs).mean(0) - cf_cov) / torch.linalg.matrix_norm(
        cf_cov
    )
    assert rel.max() < 0.02


def test_monte_carlo_is_seeded_and_unbiased_form() -> None:
    reg, logvar, grids, strides = _candidates()
    a = box_moments_monte_carlo(
        reg, logvar, grids, strides, num_samples=50, generator=torch.Generator().manual_seed(3)
    )
    b = box_moments_monte_carlo(
        reg, logvar, grids, strides, num_samples=50, generator=torch.Generator().manual_seed(3)
    )
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert torch.equal(a[1], a[1].transpose(1, 2))


def test_monte_carlo_errors() -> None:
    reg, logvar, grids, strides = _candidates()
    with pytest.raises(ValueError, match="num_samples must be >= 2"):
        box_moments_monte_carlo(
            reg, logvar, grids, strides, num_samples=1, generator=torch.Generator()
        )
    with pytest.raises(ValueError, match=r"reg must have shape \(N, 4\)"):
        box_moments_monte_carlo(
            reg[0], logvar[0], grids[0], strides[0], num_samples=10, generator=torch.Generator()
        )


def test_x_and_y_blocks_are_uncorrelated_but_corners_are_not() -> None:
    reg, logvar, grids, strides = _candidates()
    _, cov = box_moments_closed_form(reg, logvar, grids, strides)
    assert cov[:, 0, 1].abs().max() == 0 and cov[:, 0, 3].abs().max() == 0
    assert (cov[:, 0, 2] != 0).all()  # x1 and x2 share dx and dw (STYLE rule 24)

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.fusion import fuse_bayesian, fuse_ifci, ifci_weights  # noqa: E402

F64 = torch.float64


def _gaussians(rng: np.random.Generator, n: int) -> tuple:
    xy = rng.uniform(0, 100, (n, 2))
    means = torch.tensor(np.concatenate([xy, xy + rng.uniform(20, 60, (n, 2))], 1), dtype=F64)
    a = rng.normal(size=(n, 4, 4)) * rng.uniform(0.5, 4.0, (n, 1, 1))
    covs = torch.tensor(a @ a.transpose(0, 2, 1) + 0.5 * np.eye(4), dtype=F64)
    return means, covs


def _ifci_reference(means: torch.Tensor, covs: torch.Tensor) -> tuple:
    """SPEC section 8, literally, for one cluster."""
    infos = [torch.linalg.inv(c) for c in covs]
    total = sum(infos)
    n = len(infos)
    det = torch.linalg.det
    denominator = n * det(total) + sum(det(j) - det(total - j) for j in infos)
    weights = [(det(total) - det(total - j) + det(j)) / denominator for j in infos]
    cov = torch.linalg.inv(sum(w * j for w, j in zip(weights, infos, strict=True)))
    mean = cov @ sum(w * j @ m for w, j, m in zip(weights, infos, means, strict=True))
    return mean, cov, torch.stack(weights)


def _is_psd(matrix: torch.Tensor, tol: float = 1e-9) -> bool:
    return bool(torch.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() >= -tol)


def test_one_member_is_returned_unchanged() -> None:
    means, covs = _gaussians(np.random.default_rng(1), 3)
    membership = torch.eye(3, dtype=torch.bool)
    for fuse in (fuse_ifci, fuse_bayesian):
        mean, cov = fuse(means, covs, membership)
        assert torch.equal(mean, means) and torch.equal(cov, covs)


@pytest.mark.parametrize("n", [2, 3, 7])
def test_identical_members_give_the_member_and_no_larger_covariance(n: int) -> None:
    means, covs = _gaussians(np.random.default_rng(2), 1)
    membership = torch.ones((1, n), dtype=torch.bool)
    mean, cov = fuse_ifci(means.repeat(n, 1), covs.repeat(n, 1, 1), membership)
    torch.testing.assert_close(mean[0], means[0], rtol=1e-10, atol=1e-9)
    assert _is_psd(covs[0] - cov[0])  # no larger ...
    torch.testing.assert_close(cov[0], covs[0], rtol=1e-9, atol=1e-9)  # ... in fact equal
    _, _, weights = ifci_weights(torch.linalg.inv(covs.repeat(n, 1, 1)), membership)
    torch.testing.assert_close(weights, torch.full((n,), 1.0 / n, dtype=F64))
    # the product of Gaussians instead shrinks by 1/n
    _, bayes = fuse_bayesian(means.repeat(n, 1), covs.repeat(n, 1, 1), membership)
    torch.testing.assert_close(bayes[0], covs[0] / n)


def test_ifci_matches_the_spec_formula_cluster_by_cluster() -> None:
    rng = np.random.default_rng(3)
    means, covs = _gaussians(rng, 12)
    labels = torch.tensor(rng.integers(0, 4, 12))
    membership = labels[None, :] == torch.arange(4)[:, None]
    membership = membership[membership.any(1)]
    mean, cov = fuse_ifci(means, covs, membership)
    k_idx, _, weights = ifci_weights(torch.linalg.inv(covs), membership)
    for k, row in enumerate(membership):
        ref_mean, ref_cov, ref_w = _ifci_reference(means[row], covs[row])
        torch.testing.assert_close(mean[k], ref_mean, rtol=1e-9, atol=1e-8)
        torch.testing.assert_close(cov[k], ref_cov, rtol=1e-9, atol=1e-9)
        torch.testing.assert_close(weights[k_idx == k], ref_w, rtol=1e-9, atol=1e-12)
        assert float(weights[k_idx == k].sum()) == pytest.approx(1.0)
        assert (weights[k_idx == k] > 0).all()


def test_ifci_is_conservative_relative_to_the_product() -> None:
    means, covs = _gaussians(np.random.default_rng(4), 5)
    membership = torch.ones((1, 5), dtype=torch.bool)
    _, ifci = fuse_ifci(means, covs, membership)
    _, bayes = fuse_bayesian(means, covs, membership)
    assert _is_psd(ifci[0] - bayes[0])
    assert torch.equal(ifci[0], ifci[0].T)


def test_scale_invariance_of_the_weights() -> None:
    """Weights are degree-0 homogeneous: tiny or huge variances give the same fusion."""
    _, covs = _gaussians(np.random.default_rng(5), 4)
    membership = torch.ones((1, 4), dtype=torch.bool)
    _, _, w = ifci_weights(torch.linalg.inv(covs), membership)
    for scale in (1e-6, 1e6):
        _, _, ws = ifci_weights(torch.linalg.inv(covs * scale), membership)
        torch.testing.assert_close(ws, w)


def test_fusion_errors_and_empty() -> None:
    means, covs = _gaussians(np.random.default_rng(6), 2)
    with pytest.raises(ValueError, match="at least one member"):
        fuse_ifci(means, covs, torch.tensor([[True, False], [False, False]]))
    with pytest.raises(ValueError, match=r"membership must be a bool \(K, 2\)"):
        fuse_ifci(means, covs, torch.ones((1, 3), dtype=torch.bool))
    with pytest.raises(ValueError, match=r"covariances must have shape \(2, 4, 4\)"):
        fuse_bayesian(means, covs[:1], torch.ones((1, 2), dtype=torch.bool))
    mean, cov = fuse_ifci(means, covs, torch.zeros((0, 2), dtype=torch.bool))
    assert mean.shape == (0, 4) and cov.shape == (0, 4, 4)

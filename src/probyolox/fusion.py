"""Fusing the Gaussians of a detection cluster: IFCI (default) and product of Gaussians.

Improved Fast Covariance Intersection (Franken & Hupper, FUSION 2005), as SPEC section 8:
with information matrices ``J_i = S_i^-1`` of the n members and ``J = sum_i J_i``,

    w_i = (det J - det(J - J_i) + det J_i) / (n det J + sum_k (det J_k - det(J - J_k)))
    S = (sum_i w_i J_i)^-1,     mu = S sum_i w_i J_i mu_i.

The denominator equals the sum of the numerators, so the weights sum to one; every numerator
is at least ``2 det J_i > 0`` (Minkowski's determinant inequality), so they are positive. Both
are homogeneous of degree 4 in the J's, so we rescale each cluster's information matrices by a
common factor before taking determinants (overflow-safe, weights unchanged). A one-member
cluster is returned bit for bit; n identical members give weights 1/n and the member itself.

The Bayesian option is the product of the Gaussians (independent measurements):
``S = (sum J_i)^-1``, ``mu = S sum J_i mu_i``; identical members shrink S by 1/n.

All functions take the flat candidate arrays and a boolean membership matrix, so every
cluster of an image is fused in one batched call.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["fuse_bayesian", "fuse_ifci", "ifci_weights"]


def _check(means: Tensor, covariances: Tensor, membership: Tensor) -> None:
    n = means.shape[0]
    if means.ndim != 2 or means.shape[1] != 4:
        raise ValueError(f"means must have shape (N, 4), got {tuple(means.shape)}")
    if covariances.shape != (n, 4, 4):
        raise ValueError(f"covariances must have shape ({n}, 4, 4), got {tuple(covariances.shape)}")
    if membership.ndim != 2 or membership.shape[1] != n or membership.dtype != torch.bool:
        raise ValueError(
            f"membership must be a bool (K, {n}) tensor, got {tuple(membership.shape)} "
            f"{membership.dtype}"
        )
    if membership.shape[0] and not bool(membership.any(dim=1).all()):
        raise ValueError("every cluster (row of membership) needs at least one member")


def _symmetric(matrix: Tensor) -> Tensor:
    return 0.5 * (matrix + matrix.transpose(-1, -2))


def ifci_weights(information: Tensor, membership: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """IFCI weights of every (cluster, member) pair.

    Parameters
    ----------
    information : Tensor[N, 4, 4]
        Information matrices ``J_i = S_i^-1`` of the candidates.
    membership : Tensor[K, N] of bool
        ``membership[k, i]``: candidate i belongs to cluster k.

    Returns
    -------
    cluster_index, member_index : Tensor[P] of int64
        The P member pairs, in row-major order of `membership`.
    weights : Tensor[P]
        ``w_i`` per pair; they sum to one within each cluster.
    """
    k_idx, i_idx = membership.nonzero(as_tuple=True)
    total = torch.einsum("kn,nab->kab", membership.to(information.dtype), information)
    # common per-cluster scale: dets are degree-4 homogeneous, the ratios do not change
    scale = 4.0 / torch.diagonal(total, dim1=-2, dim2=-1).sum(-1)
    s = scale[k_idx].reshape(-1, 1, 1)
    j_total = total[k_idx] * s
    j_member = information[i_idx] * s
    numerator = (
        torch.linalg.det(j_total)
        - torch.linalg.det(j_total - j_member)
        + torch.linalg.det(j_member)
    )
    denominator = torch.zeros(
        membership.shape[0], dtype=information.dtype, device=information.device
    )
    denominator.index_add_(0, k_idx, numerator)
    return k_idx, i_idx, numerator / denominator[k_idx]


def _weighted_fusion(
    means: Tensor, information: Tensor, k_idx: Tensor, i_idx: Tensor, weights: Tensor, k: int
) -> tuple[Tensor, Tensor]:
    w = weights.reshape(-1, 1, 1)
    fused_info = torch.zeros((k, 4, 4), dtype=means.dtype, device=means.device)
    fused_info.index_add_(0, k_idx, w * information[i_idx])
    info_mean = torch.zeros((k, 4), dtype=means.dtype, device=means.device)
    info_mean.index_add_(
        0, k_idx, (w * information[i_idx] @ means[i_idx].unsqueeze(-1)).squeeze(-1)
    )
    cov = _symmetric(torch.linalg.inv(_symmetric(fused_info)))
    mean = (cov @ info_mean.unsqueeze(-1)).squeeze(-1)
    return mean, cov


def _finish(
    means: Tensor, covariances: Tensor, membership: Tensor, mean: Tensor, cov: Tensor
) -> tuple[Tensor, Tensor]:
    """Return single-member clusters exactly (no inverse round trip)."""
    single = membership.sum(dim=1) == 1
    if bool(single.any()):
        first = membership.to(torch.int64).argmax(dim=1)
        mean = torch.where(single[:, None], means[first], mean)
        cov = torch.where(single[:, None, None], covariances[first], cov)
    return mean, cov


def fuse_ifci(means: Tensor, covariances: Tensor, membership: Tensor) -> tuple[Tensor, Tensor]:
    """Fuse each cluster with Improved Fast Covariance Intersection.

    Parameters
    ----------
    means : Tensor[N, 4]
        Candidate box means, xyxy pixels.
    covariances : Tensor[N, 4, 4]
        Candidate covariances, pixels squared, symmetric positive definite.
    membership : Tensor[K, N] of bool
        Cluster membership; every row has at least one member.

    Returns
    -------
    mean : Tensor[K, 4]
        Fused means.
    cov : Tensor[K, 4, 4]
        Fused covariances (exactly symmetric).

    Examples
    --------
    >>> mu = torch.tensor([[0., 0, 10, 10], [0., 0, 10, 10]], dtype=torch.float64)
    >>> cov = torch.eye(4, dtype=torch.float64).repeat(2, 1, 1)
    >>> m, c = fuse_ifci(mu, cov, torch.tensor([[True, True]]))
    >>> m.tolist(), torch.allclose(c[0], cov[0])
    ([[0.0, 0.0, 10.0, 10.0]], True)
    """
    _check(means, covariances, membership)
    k = membership.shape[0]
    if k == 0:
        return means.new_zeros((0, 4)), means.new_zeros((0, 4, 4))
    information = _symmetric(torch.linalg.inv(covariances))
    k_idx, i_idx, weights = ifci_weights(information, membership)
    mean, cov = _weighted_fusion(means, information, k_idx, i_idx, weights, k)
    return _finish(means, covariances, membership, mean, cov)


def fuse_bayesian(means: Tensor, covariances: Tensor, membership: Tensor) -> tuple[Tensor, Tensor]:
    """Fuse each cluster as the product of its Gaussians (information sum).

    Same parameters and returns as :func:`fuse_ifci`.
    """
    _check(means, covariances, membership)
    k = membership.shape[0]
    if k == 0:
        return means.new_zeros((0, 4)), means.new_zeros((0, 4, 4))
    information = _symmetric(torch.linalg.inv(covariances))
    k_idx, i_idx = membership.nonzero(as_tuple=True)
    weights = torch.ones(k_idx.shape[0], dtype=means.dtype, device=means.device)
    mean, cov = _weighted_fusion(means, information, k_idx, i_idx, weights, k)
    return _finish(means, covariances, membership, mean, cov)

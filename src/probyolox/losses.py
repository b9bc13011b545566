"""Training losses of Prob-YOLOX (SPEC section 8): Energy Score and Sample-IoU.

Both are energy scores (Gneiting & Raftery 2007; Harakeh & Waslander, "Estimating and
Evaluating Regression Predictive Uncertainty in Deep Object Detectors", ICLR 2021) of the
predicted delta distribution ``N(mu, diag(exp(logvar)))`` against the target, estimated from
M reparameterised samples ``z_m = mu + exp(logvar / 2) * eps_m``:

    ES = 1/M sum_m d(z_m, z*) - 1/(2 (M - 1)) sum_{m < M} d(z_m, z_{m+1})

with ``d`` the Euclidean norm in delta space (:func:`energy_score_loss`, replacing YOLOX's L1
loss) or ``1 - IoU`` of the decoded boxes (:func:`sample_iou_loss`, replacing the IoU
loss). The energy score is strictly proper: its expectation is minimal when the predicted
distribution is the target distribution, so it trains mean and variance together.

Options for comparing with the released code, which uses an L1 norm in delta space and
``1 - IoU^2`` for Sample-IoU (weighted 5): ``norm="l1"`` and ``iou_power=2``.

These are the loss terms only, as standalone functions; the training loop (SimOTA
assignment, objectness and class losses) is :mod:`probyolox.train`.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

from .boxdist import decode_boxes

__all__ = [
    "SAMPLE_LOG_SIZE_CLAMP",
    "energy_score_from_samples",
    "energy_score_loss",
    "paired_iou",
    "reparameterize",
    "sample_iou_from_samples",
    "sample_iou_loss",
]

#: Sampled ``dw, dh`` are clamped to +-this before ``exp`` in Sample-IoU: ``e^10 = 22026``
#: strides, far beyond any input, yet finite areas in float32.
SAMPLE_LOG_SIZE_CLAMP = 10.0


def _samples(
    mu: Tensor, logvar: Tensor, num_samples: int, generator: torch.Generator | None
) -> Tensor:
    if num_samples < 2:
        raise ValueError(f"num_samples must be >= 2, got {num_samples}")
    if mu.shape != logvar.shape or mu.ndim != 2 or mu.shape[-1] != 4:
        raise ValueError(
            f"mu and logvar must both have shape (N, 4), got {tuple(mu.shape)} and "
            f"{tuple(logvar.shape)}"
        )
    eps = torch.randn(
        (mu.shape[0], num_samples, 4), generator=generator, dtype=mu.dtype, device=mu.device
    )
    return reparameterize(mu, logvar, eps)  # (N, M, 4)


def reparameterize(mu: Tensor, logvar: Tensor, eps: Tensor) -> Tensor:
    """Return the samples ``mu + exp(logvar / 2) * eps``.

    `mu`, `logvar` are Tensor[N, D], `eps` standard-normal draws Tensor[N, M, D]; the
    result is Tensor[N, M, D].
    """
    return mu.unsqueeze(1) + torch.exp(0.5 * logvar).unsqueeze(1) * eps


def _energy(to_target: Tensor, consecutive: Tensor) -> Tensor:
    m = to_target.shape[1]
    return to_target.mean(dim=1) - consecutive.sum(dim=1) / (2.0 * (m - 1))


def energy_score_from_samples(samples: Tensor, target: Tensor, *, norm: str = "l2") -> Tensor:
    """Energy-score estimate from samples (any dimension D).

    Parameters
    ----------
    samples : Tensor[N, M, D]
        M >= 2 independent draws of each predictive distribution.
    target : Tensor[N, D]
        Observations.
    norm : {"l2", "l1"}
        Euclidean distance (the energy score; paper) or L1 (released code; then the score
        is the sum of the per-coordinate CRPS).

    Returns
    -------
    Tensor[N]
        ``mean_m d(z_m, t) - sum_m d(z_m, z_{m+1}) / (2 (M - 1))``; unbiased.

    Examples
    --------
    >>> z = torch.tensor([[[0.0], [2.0]]])  # two samples of a 1-D distribution
    >>> energy_score_from_samples(z, torch.tensor([[1.0]]))  # (1 + 1) / 2 - 2 / 2
    tensor([0.])
    """
    if samples.ndim != 3 or samples.shape[1] < 2:
        raise ValueError(f"samples must have shape (N, M >= 2, D), got {tuple(samples.shape)}")
    if target.shape != (samples.shape[0], samples.shape[2]):
        raise ValueError(
            f"target must have shape {(samples.shape[0], samples.shape[2])}, got "
            f"{tuple(target.shape)}"
        )
    if norm not in ("l2", "l1"):
        raise ValueError(f"norm must be 'l2' or 'l1', got {norm!r}")
    order = 2 if norm == "l2" else 1
    to_target = torch.linalg.vector_norm(samples - target.unsqueeze(1), ord=order, dim=-1)
    consecutive = torch.linalg.vector_norm(samples[:, 1:] - samples[:, :-1], ord=order, dim=-1)
    return _energy(to_target, consecutive)


def paired_iou(a: Tensor, b: Tensor) -> Tensor:
    """Elementwise IoU of xyxy boxes ``Tensor[..., 4]`` (broadcast); 0 for empty unions."""
    lt = torch.maximum(a[..., :2], b[..., :2])
    rb = torch.minimum(a[..., 2:], b[..., 2:])
    inter = (rb - lt).clamp(min=0).prod(dim=-1)
    area_a = (a[..., 2:] - a[..., :2]).clamp(min=0).prod(dim=-1)
    area_b = (b[..., 2:] - b[..., :2]).clamp(min=0).prod(dim=-1)
    return inter / (area_a + area_b - inter).clamp(min=torch.finfo(a.dtype).tiny)


def sample_iou_from_samples(
    samples: Tensor,
    target_boxes: Tensor,
    grids: Tensor,
    strides: Tensor,
    *,
    iou_power: int = 1,
) -> Tensor:
    """Sample-IoU: the energy score with distance ``1 - IoU**p`` of decoded delta samples.

    Parameters
    ----------
    samples : Tensor[N, M, 4]
        Delta samples ``(dx, dy, dw, dh)``; ``dw, dh`` are clamped to
        ``+-SAMPLE_LOG_SIZE_CLAMP`` before decoding (finite in float32).
    target_boxes : Tensor[N, 4]
        Ground-truth boxes, xyxy network-input pixels.
    grids : Tensor[N, 2]
        Anchor grid cells.
    strides : Tensor[N]
        Anchor strides, pixels.
    iou_power : int
        ``p``: 1 (paper) or 2 (released code).

    Returns
    -------
    Tensor[N]
        In ``[-1/2, 1]``.
    """
    if samples.ndim != 3 or samples.shape[1] < 2 or samples.shape[2] != 4:
        raise ValueError(f"samples must have shape (N, M >= 2, 4), got {tuple(samples.shape)}")
    if iou_power < 1:
        raise ValueError(f"iou_power must be >= 1, got {iou_power}")
    clamped = torch.cat(
        [samples[..., :2], samples[..., 2:].clamp(-SAMPLE_LOG_SIZE_CLAMP, SAMPLE_LOG_SIZE_CLAMP)],
        dim=-1,
    )
    boxes = decode_boxes(clamped, grids.unsqueeze(1), strides.unsqueeze(1))  # (N, M, 4)
    to_target = 1.0 - paired_iou(boxes, target_boxes.unsqueeze(1)) ** iou_power
    consecutive = 1.0 - paired_iou(boxes[:, 1:], boxes[:, :-1]) ** iou_power
    return _energy(to_target, consecutive)


def energy_score_loss(
    mu: Tensor,
    logvar: Tensor,
    target: Tensor,
    *,
    num_samples: int = 1000,
    norm: Literal["l2", "l1"] = "l2",
    generator: torch.Generator | None = None,
) -> Tensor:
    """Energy score of the delta distribution against target deltas (per box).

    Parameters
    ----------
    mu, logvar : Tensor[N, 4]
        Predicted deltas ``(dx, dy, dw, dh)`` and their log-variances.
    target : Tensor[N, 4]
        Target deltas (the ground-truth box encoded at the same anchor).
    num_samples : int
        M >= 2 reparameterised samples.
    norm : {"l2", "l1"}
        Distance in delta space (``"l1"`` as the released code).
    generator : torch.Generator, optional
        Source of the draws (seed it for reproducible losses).

    Returns
    -------
    Tensor[N]
        Loss per box (differentiable in `mu` and `logvar`); average it as you weight boxes.
    """
    if target.shape != mu.shape:
        raise ValueError(f"target must have shape {tuple(mu.shape)}, got {tuple(target.shape)}")
    if norm not in ("l2", "l1"):
        raise ValueError(f"norm must be 'l2' or 'l1', got {norm!r}")
    return energy_score_from_samples(_samples(mu, logvar, num_samples, generator), target,
                                     norm=norm)


def sample_iou_loss(
    mu: Tensor,
    logvar: Tensor,
    target_boxes: Tensor,
    grids: Tensor,
    strides: Tensor,
    *,
    num_samples: int = 1000,
    iou_power: int = 1,
    generator: torch.Generator | None = None,
) -> Tensor:
    """Sample-IoU: the energy score with the distance ``1 - IoU**p`` of decoded boxes.

    Sampled log-sizes are clamped at ``+-SAMPLE_LOG_SIZE_CLAMP`` before decoding (see
    :func:`sample_iou_from_samples`), so large log-variances give a finite loss.

    Parameters
    ----------
    mu, logvar : Tensor[N, 4]
        Predicted deltas and log-variances.
    target_boxes : Tensor[N, 4]
        Ground-truth boxes, xyxy network-input pixels.
    grids : Tensor[N, 2]
        Anchor grid cells.
    strides : Tensor[N]
        Anchor strides in pixels.
    num_samples : int
        M >= 2 samples.
    iou_power : int
        ``p``: 1 (paper), 2 (released code).
    generator : torch.Generator, optional
        Source of the draws.

    Returns
    -------
    Tensor[N]
        Loss per box.
    """
    if iou_power < 1:
        raise ValueError(f"iou_power must be >= 1, got {iou_power}")
    z = _samples(mu, logvar, num_samples, generator)
    return sample_iou_from_samples(z, target_boxes, grids, strides, iou_power=iou_power)

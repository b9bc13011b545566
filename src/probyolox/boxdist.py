"""The box distribution of Prob-YOLOX: from Gaussian deltas to a Gaussian over xyxy pixels.

A head output gives, per anchor point with grid cell ``(gx, gy)`` and stride ``s``, the
deltas ``z = (dx, dy, dw, dh) ~ N(mu, diag(exp(logvar)))`` (SPEC section 8). They decode to

    cx = (gx + dx) s,   cy = (gy + dy) s,   w = exp(dw) s,   h = exp(dh) s,
    box = (cx - w/2, cy - h/2, cx + w/2, cy + h/2)     (xyxy, network-input pixels).

Two ways to get the box mean and its 4x4 covariance over ``(x1, y1, x2, y2)``:

* :func:`box_moments_closed_form` (default): exact. ``cx`` is Gaussian and ``w`` log-normal,
  independent of each other, so with ``v = exp(logvar)``::

      E[cx] = (gx + dx) s                    Var[cx] = s^2 v_x
      E[w]  = s exp(dw + v_w / 2)            Var[w]  = s^2 (exp(v_w) - 1) exp(2 dw + v_w)
      Var[x1] = Var[x2] = Var[cx] + Var[w] / 4,     Cov[x1, x2] = Var[cx] - Var[w] / 4

  and the same for ``y`` with ``dy, dh``; the x and y coordinates are uncorrelated. (A
  diagonal Gaussian in delta space is not diagonal over xyxy: x1 and x2 share dx and dw.)
* :func:`box_moments_monte_carlo`: the paper's estimator (eq. 1): draw M deltas, decode,
  take the sample mean and the unbiased sample covariance. It converges to the closed form.

Everything is torch, batched over leading dimensions; use float64 for post-processing.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "box_moments_closed_form",
    "box_moments_monte_carlo",
    "decode_boxes",
]


def decode_boxes(reg: Tensor, grids: Tensor, strides: Tensor) -> Tensor:
    """Official YOLOX decoding of deltas to xyxy boxes (the point estimate).

    Parameters
    ----------
    reg : Tensor[..., 4]
        Deltas ``(dx, dy, dw, dh)`` in grid units.
    grids : Tensor[..., 2]
        Grid cells ``(gx, gy)`` (broadcast against `reg`).
    strides : Tensor[...]
        Strides in pixels.

    Returns
    -------
    Tensor[..., 4]
        xyxy boxes in network-input pixels.
    """
    s = strides.unsqueeze(-1)
    centre = (grids + reg[..., :2]) * s
    half = 0.5 * torch.exp(reg[..., 2:]) * s
    return torch.cat([centre - half, centre + half], dim=-1)


def _assemble_covariance(var_c: Tensor, var_s: Tensor) -> Tensor:
    """(..., 2) centre variances and (..., 2) size variances -> (..., 4, 4) over xyxy."""
    diag = var_c + 0.25 * var_s  # Var[x1] = Var[x2], Var[y1] = Var[y2]
    cross = var_c - 0.25 * var_s  # Cov[x1, x2], Cov[y1, y2]
    cov = var_c.new_zeros((*var_c.shape[:-1], 4, 4))
    for axis in (0, 1):  # x: rows/cols 0, 2; y: rows/cols 1, 3
        lo, hi = axis, axis + 2
        cov[..., lo, lo] = diag[..., axis]
        cov[..., hi, hi] = diag[..., axis]
        cov[..., lo, hi] = cross[..., axis]
        cov[..., hi, lo] = cross[..., axis]
    return cov


def box_moments_closed_form(
    reg: Tensor, logvar: Tensor, grids: Tensor, strides: Tensor
) -> tuple[Tensor, Tensor]:
    """Exact mean and covariance of the decoded box under Gaussian deltas.

    Parameters
    ----------
    reg : Tensor[..., 4]
        Mean deltas ``(dx, dy, dw, dh)``, grid units.
    logvar : Tensor[..., 4]
        Log-variances of the deltas (diagonal covariance in delta space).
    grids : Tensor[..., 2]
        Grid cells ``(gx, gy)``.
    strides : Tensor[...]
        Strides in pixels.

    Returns
    -------
    mean : Tensor[..., 4]
        ``E[box]``, xyxy, network-input pixels. Note ``E[w] = s exp(dw + v/2)`` is larger
        than the official point estimate ``s exp(dw)`` (the log-normal median).
    cov : Tensor[..., 4, 4]
        Covariance over ``(x1, y1, x2, y2)``, pixels squared, symmetric positive definite
        for finite log-variances.

    Examples
    --------
    >>> m, c = box_moments_closed_form(torch.zeros(4, dtype=torch.float64),
    ...     torch.full((4,), -40.0, dtype=torch.float64), torch.zeros(2, dtype=torch.float64),
    ...     torch.tensor(8.0, dtype=torch.float64))
    >>> m.tolist()  # zero variance: the official decode, a 8x8 box around (0, 0)
    [-4.0, -4.0, 4.0, 4.0]
    """
    s = strides.unsqueeze(-1)
    var = torch.exp(logvar)
    mean_c = (grids + reg[..., :2]) * s
    var_c = var[..., :2] * s * s
    mean_s = torch.exp(reg[..., 2:] + 0.5 * var[..., 2:]) * s
    var_s = torch.expm1(var[..., 2:]) * torch.exp(2.0 * reg[..., 2:] + var[..., 2:]) * s * s
    mean = torch.cat([mean_c - 0.5 * mean_s, mean_c + 0.5 * mean_s], dim=-1)
    return mean, _assemble_covariance(var_c, var_s)


def box_moments_monte_carlo(
    reg: Tensor,
    logvar: Tensor,
    grids: Tensor,
    strides: Tensor,
    *,
    num_samples: int,
    generator: torch.Generator,
) -> tuple[Tensor, Tensor]:
    """Sample mean and unbiased sample covariance of decoded delta samples (paper eq. 1).

    Parameters
    ----------
    reg, logvar : Tensor[N, 4]
        Mean deltas and their log-variances.
    grids : Tensor[N, 2]
        Grid cells.
    strides : Tensor[N]
        Strides in pixels.
    num_samples : int
        M >= 2 samples per box.
    generator : torch.Generator
        Source of the standard-normal draws (on the tensors' device); the draws are
        ``(N, M, 4)`` in one call, so a seeded generator gives reproducible results.

    Returns
    -------
    mean : Tensor[N, 4]
        Sample mean, xyxy network-input pixels.
    cov : Tensor[N, 4, 4]
        Unbiased sample covariance (divisor ``M - 1``), pixels squared, exactly symmetric.
    """
    if num_samples < 2:
        raise ValueError(f"num_samples must be >= 2, got {num_samples}")
    if reg.ndim != 2 or reg.shape[-1] != 4:
        raise ValueError(f"reg must have shape (N, 4), got {tuple(reg.shape)}")
    n = reg.shape[0]
    eps = torch.randn((n, num_samples, 4), generator=generator, dtype=reg.dtype, device=reg.device)
    samples = reg.unsqueeze(1) + torch.exp(0.5 * logvar).unsqueeze(1) * eps
    boxes = decode_boxes(samples, grids.unsqueeze(1), strides.unsqueeze(1))  # (N, M, 4)
    mean = boxes.mean(dim=1)
    centred = boxes - mean.unsqueeze(1)
    cov = centred.transpose(1, 2) @ centred / (num_samples - 1)
    return mean, 0.5 * (cov + cov.transpose(1, 2))

"""Box IoU and greedy non-maximum suppression in pure torch (no torchvision).

Semantics as ``torchvision.ops.nms`` / ``batched_nms``: candidates are visited in
descending score order (ties: lower index first, a stable sort); each kept box suppresses
every later box of the same group whose IoU with it is **strictly greater** than the
threshold. The kept indices come back in visiting order.

The pairwise IoU matrix is computed in one vectorised call; the sequential greedy pass then
runs over a boolean matrix on the CPU (cost O(K^2) memory for K candidates of one image,
a few MB for the ~3.5k anchors of a 416 px YOLOX input).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

__all__ = ["batched_nms", "box_iou", "nms"]


def box_iou(boxes1: Tensor, boxes2: Tensor) -> Tensor:
    """Pairwise IoU of xyxy boxes.

    Parameters
    ----------
    boxes1 : Tensor[N, 4]
        xyxy with ``x1 <= x2``, ``y1 <= y2``.
    boxes2 : Tensor[M, 4]
        Same format.

    Returns
    -------
    Tensor[N, M]
        IoU in [0, 1]; 0 where the union has zero area.

    Examples
    --------
    >>> box_iou(torch.tensor([[0., 0., 2., 2.]]), torch.tensor([[1., 0., 3., 2.]]))
    tensor([[0.3333]])
    """
    area1 = (boxes1[:, 2] - boxes1[:, 0]) * (boxes1[:, 3] - boxes1[:, 1])
    area2 = (boxes2[:, 2] - boxes2[:, 0]) * (boxes2[:, 3] - boxes2[:, 1])
    lt = torch.maximum(boxes1[:, None, :2], boxes2[None, :, :2])
    rb = torch.minimum(boxes1[:, None, 2:], boxes2[None, :, 2:])
    wh = (rb - lt).clamp(min=0)
    inter = wh[..., 0] * wh[..., 1]
    union = area1[:, None] + area2[None, :] - inter
    return torch.where(union > 0, inter / union.clamp(min=torch.finfo(union.dtype).tiny), 0.0)


def _greedy(suppress: np.ndarray) -> list[int]:
    """Greedy pass over ``suppress[i, j]`` (i suppresses j, only j > i set)."""
    n = suppress.shape[0]
    removed = np.zeros(n, dtype=bool)
    keep = []
    for i in range(n):
        if removed[i]:
            continue
        keep.append(i)
        removed |= suppress[i]
    return keep


def batched_nms(boxes: Tensor, scores: Tensor, groups: Tensor, iou_threshold: float) -> Tensor:
    """NMS independently within each group (class-aware NMS with ``groups = labels``).

    Parameters
    ----------
    boxes : Tensor[N, 4]
        xyxy boxes.
    scores : Tensor[N]
        Higher is better.
    groups : Tensor[N] of int
        Boxes only suppress boxes of the same group.
    iou_threshold : float
        Suppress when IoU is strictly greater than this.

    Returns
    -------
    Tensor[K] of int64
        Indices of the kept boxes, by descending score (ties by index), on `boxes`' device.

    Examples
    --------
    >>> b = torch.tensor([[0., 0, 10, 10], [1., 0, 11, 10], [0., 0, 10, 10]])
    >>> batched_nms(b, torch.tensor([0.9, 0.8, 0.7]), torch.tensor([0, 0, 1]), 0.5).tolist()
    [0, 2]
    """
    if boxes.ndim != 2 or boxes.shape[-1] != 4:
        raise ValueError(f"boxes must have shape (N, 4), got {tuple(boxes.shape)}")
    n = boxes.shape[0]
    if scores.shape != (n,) or groups.shape != (n,):
        raise ValueError(
            f"scores and groups must have shape ({n},), got {tuple(scores.shape)} and "
            f"{tuple(groups.shape)}"
        )
    if not 0.0 <= iou_threshold <= 1.0:
        raise ValueError(f"iou_threshold must be in [0, 1], got {iou_threshold}")
    if n == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    order = torch.sort(scores, descending=True, stable=True).indices
    sorted_boxes, sorted_groups = boxes[order], groups[order]
    suppress = (box_iou(sorted_boxes, sorted_boxes) > iou_threshold) & (
        sorted_groups[:, None] == sorted_groups[None, :]
    )
    suppress = torch.triu(suppress, diagonal=1)
    keep = _greedy(suppress.cpu().numpy())
    return order[torch.as_tensor(keep, dtype=torch.int64, device=boxes.device)]


def nms(boxes: Tensor, scores: Tensor, iou_threshold: float) -> Tensor:
    """Single-group NMS: :func:`batched_nms` with every box in one group."""
    groups = torch.zeros(boxes.shape[0], dtype=torch.int64, device=boxes.device)
    return batched_nms(boxes, scores, groups, iou_threshold)

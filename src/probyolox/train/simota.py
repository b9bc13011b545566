"""SimOTA label assignment of YOLOX (Ge et al., "YOLOX: Exceeding YOLO Series in 2021").

Follows Megvii-BaseDetection/YOLOX ``yolox/models/yolo_head.py`` (``get_assignments``,
``get_in_boxes_info``, ``dynamic_k_matching``; Apache-2.0, (c) 2021 Megvii Inc.), the
version with the 2.5-stride centre prior (YOLOX 0.1-0.2). Our changes:

* boxes are xyxy throughout (the official code mixes cxcywh and xyxy);
* the per-gt ``topk`` loop of ``dynamic_k_matching`` is one stable ``argsort`` over the cost
  matrix (ties go to the lower anchor index; ``topk`` leaves them unspecified);
* the summed class BCE of the cost is evaluated in ``O(A C + G A)`` from the identity
  ``sum_c BCE(p_c, onehot_c) = sum_c -log(1 - p_c) - log p_y + log(1 - p_y)``
  instead of materialising a ``(G, A, C)`` tensor; logs are clamped at -100 as
  ``torch.nn.functional.binary_cross_entropy`` does, so the values agree;
* no candidates (every anchor far from every gt) gives no positives instead of an error.

For every gt, SimOTA takes the ``k`` candidates of lowest cost
``cls_cost + 3 (-log IoU) + 1e5 [not (in box and in centre region)]`` where
``k = max(1, int(sum of the gt's 10 largest IoUs))``; an anchor claimed by several gts keeps
the one of lowest cost.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from ..nms import box_iou

__all__ = ["IOU_COST_EPS", "SimOTAAssignment", "candidate_masks", "simota_assign"]

#: ``-log(IoU + eps)`` in the cost (YOLOX literal 1e-8).
IOU_COST_EPS = 1e-8
#: Lower clamp of the logs in the class cost (as ``F.binary_cross_entropy``).
_LOG_CLAMP = -100.0


class SimOTAAssignment(NamedTuple):
    """Positives of one image.

    Attributes
    ----------
    fg_mask : Tensor[A] of bool
        Anchors assigned to some gt (the objectness target).
    matched_gt : Tensor[F] of int64
        For the ``F = fg_mask.sum()`` positives, in anchor order: index of their gt.
    matched_iou : Tensor[F]
        IoU of each positive's predicted box with its gt (YOLOX's IoU-aware class target).
    """

    fg_mask: Tensor
    matched_gt: Tensor
    matched_iou: Tensor

    @staticmethod
    def empty(num_anchors: int, device: torch.device, dtype: torch.dtype) -> SimOTAAssignment:
        """No positives."""
        return SimOTAAssignment(
            torch.zeros(num_anchors, dtype=torch.bool, device=device),
            torch.zeros(0, dtype=torch.int64, device=device),
            torch.zeros(0, dtype=dtype, device=device),
        )


def candidate_masks(
    gt_boxes: Tensor, grids: Tensor, strides: Tensor, *, center_radius: float
) -> tuple[Tensor, Tensor]:
    """Which anchor centres lie in each gt box and in its centre region.

    Parameters
    ----------
    gt_boxes : Tensor[G, 4]
        xyxy, network-input pixels.
    grids : Tensor[A, 2]
        Anchor grid cells ``(gx, gy)``; the anchor centre is ``(g + 0.5) * stride``.
    strides : Tensor[A]
        Anchor strides, pixels.
    center_radius : float
        Half side of the centre region, in strides.

    Returns
    -------
    in_box, in_centre : Tensor[G, A] of bool
        Strictly inside the box; strictly inside ``gt centre +- center_radius * stride``.
    """
    centres = (grids + 0.5) * strides[:, None]  # (A, 2)
    lt = centres[None] - gt_boxes[:, None, :2]
    rb = gt_boxes[:, None, 2:] - centres[None]
    in_box = torch.cat([lt, rb], dim=-1).amin(dim=-1) > 0.0
    gt_centre = 0.5 * (gt_boxes[:, :2] + gt_boxes[:, 2:])  # (G, 2)
    radius = center_radius * strides[None, :, None]  # (1, A, 1)
    offset = (centres[None] - gt_centre[:, None]).abs()
    in_centre = (radius - offset).amin(dim=-1) > 0.0
    return in_box, in_centre


def _class_cost(cls_logits: Tensor, obj_logits: Tensor, gt_classes: Tensor) -> Tensor:
    """(F, C), (F,), (G,) -> (G, F): sum over classes of BCE(sqrt(p_cls p_obj), one-hot)."""
    p = (cls_logits.sigmoid() * obj_logits.sigmoid()[:, None]).sqrt()
    log_p = torch.log(p).clamp(min=_LOG_CLAMP)
    log_q = torch.log1p(-p).clamp(min=_LOG_CLAMP)
    negative = -log_q.sum(dim=1)  # (F,) every class a negative
    pick = gt_classes.long()
    return negative[None, :] - log_p[:, pick].T + log_q[:, pick].T


@torch.no_grad()
def simota_assign(
    pred_boxes: Tensor,
    obj_logits: Tensor,
    cls_logits: Tensor,
    grids: Tensor,
    strides: Tensor,
    gt_boxes: Tensor,
    gt_classes: Tensor,
    *,
    center_radius: float = 2.5,
    candidate_topk: int = 10,
    iou_cost_weight: float = 3.0,
    outside_cost: float = 1e5,
) -> SimOTAAssignment:
    """Assign the anchors of one image to its ground truth (SimOTA, no gradient).

    Parameters
    ----------
    pred_boxes : Tensor[A, 4]
        Decoded predicted boxes (the mean deltas), xyxy network-input pixels.
    obj_logits : Tensor[A]
        Objectness logits.
    cls_logits : Tensor[A, C]
        Class logits.
    grids : Tensor[A, 2]
        Anchor grid cells.
    strides : Tensor[A]
        Anchor strides, pixels.
    gt_boxes : Tensor[G, 4]
        Ground-truth boxes, xyxy network-input pixels (G may be 0).
    gt_classes : Tensor[G]
        Their class ids in ``[0, C)``.
    center_radius, candidate_topk, iou_cost_weight, outside_cost
        See :class:`~probyolox.train.config.LossConfig`.

    Returns
    -------
    SimOTAAssignment

    Examples
    --------
    >>> grids = torch.tensor([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    >>> strides = torch.full((3,), 8.0)
    >>> gt = torch.tensor([[0.0, 0.0, 16.0, 8.0]])
    >>> pred = torch.tensor([[0.0, 0.0, 16.0, 8.0], [8.0, 0.0, 16.0, 8.0], [40., 40, 48, 48]])
    >>> a = simota_assign(pred, torch.zeros(3), torch.zeros(3, 1), grids, strides, gt,
    ...                   torch.tensor([0]))
    >>> a.fg_mask.tolist(), a.matched_iou.tolist()  # k = int(1 + 0.5) = 1: the best anchor
    ([True, False, False], [1.0])
    """
    num_anchors = pred_boxes.shape[0]
    num_gt = gt_boxes.shape[0]
    if num_gt == 0:
        return SimOTAAssignment.empty(num_anchors, pred_boxes.device, pred_boxes.dtype)
    in_box, in_centre = candidate_masks(gt_boxes, grids, strides, center_radius=center_radius)
    candidates = (in_box | in_centre).any(dim=0)  # (A,)
    num_cand = int(candidates.sum())
    if num_cand == 0:
        return SimOTAAssignment.empty(num_anchors, pred_boxes.device, pred_boxes.dtype)
    both = (in_box & in_centre)[:, candidates]  # (G, F)
    ious = box_iou(gt_boxes, pred_boxes[candidates])  # (G, F)
    cost = (
        _class_cost(cls_logits[candidates].float(), obj_logits[candidates].float(), gt_classes)
        + iou_cost_weight * -torch.log(ious + IOU_COST_EPS)
        + outside_cost * (~both).to(ious.dtype)
    )
    topk = min(candidate_topk, num_cand)
    dynamic_k = ious.topk(topk, dim=1).values.sum(dim=1).int().clamp(min=1)  # (G,)
    order = cost.argsort(dim=1, stable=True)
    ranks = torch.empty_like(order)
    ranks.scatter_(1, order, torch.arange(num_cand, device=order.device).expand(num_gt, -1))
    matching = ranks < dynamic_k[:, None]  # (G, F)
    multiple = matching.sum(dim=0) > 1
    if bool(multiple.any()):
        best = cost[:, multiple].argmin(dim=0)
        matching[:, multiple] = False
        matching[best, multiple.nonzero().squeeze(1)] = True
    fg_cand = matching.any(dim=0)
    matched_gt = matching[:, fg_cand].int().argmax(dim=0)
    matched_iou = (matching * ious).sum(dim=0)[fg_cand]
    fg_mask = torch.zeros(num_anchors, dtype=torch.bool, device=pred_boxes.device)
    fg_mask[candidates.nonzero().squeeze(1)[fg_cand]] = True
    return SimOTAAssignment(fg_mask, matched_gt.long(), matched_iou)

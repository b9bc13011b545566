"""Post-processing of Prob-YOLOX head outputs (SPEC section 8), batched, torchvision-free.

Per image:

1. **Score filter.** ``score = sigmoid(obj) * max_c sigmoid(cls_c)`` (the official YOLOX
   score, one class per anchor; with ``classes`` the maximum runs over that subset), keep
   ``score >= score_threshold``.
2. **Box distribution** of every candidate in network-input pixels
   (:mod:`probyolox.boxdist`, closed form or Monte Carlo).
3. **Class-aware NMS** (IoU > ``nms_iou_threshold`` suppresses) on the box means picks the
   cluster centres.
4. **Clustering**: a centre's cluster is every candidate of its class with IoU >
   ``cluster_iou_threshold`` to it (itself included). With NMS at 0.7 and clusters at 0.9 the
   clusters are disjoint (Jaccard distance is a metric: two members of both clusters would
   put the centres within IoU > 0.8 of each other, which NMS forbids).
5. **Fusion** of each cluster (:mod:`probyolox.fusion`); score and label are the centre's.
6. **Rescale** to the original image: boxes by the letterbox scale, covariances ``D S D``.

Computation runs in float64 from step 2 on. Output boxes are not clipped to the image (as
the official ``postprocess``); covariances are over ``(x1, y1, x2, y2)`` in pixels squared.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import Tensor

from .boxdist import box_moments_closed_form, box_moments_monte_carlo
from .config import PostprocessConfig
from .fusion import fuse_bayesian, fuse_ifci
from .letterbox import LetterboxGeometry
from .models.head import HeadOutput
from .nms import batched_nms, box_iou

__all__ = ["ImageResult", "postprocess"]

logger = logging.getLogger(__name__)


class ImageResult(NamedTuple):
    """Detections of one image, still as torch tensors (float64, original-image pixels).

    Attributes
    ----------
    boxes : Tensor[N, 4]
        Box means, xyxy, continuous pixel coordinates of the original image.
    covariances : Tensor[N, 4, 4]
        Covariances over ``(x1, y1, x2, y2)``, pixels squared.
    scores : Tensor[N]
        ``objectness * class probability`` in [0, 1], descending.
    labels : Tensor[N] of int64
        Class ids.
    """

    boxes: Tensor
    covariances: Tensor
    scores: Tensor
    labels: Tensor

    @staticmethod
    def empty(device: torch.device | None = None) -> ImageResult:
        """No detections."""
        f64 = torch.float64
        return ImageResult(
            torch.zeros((0, 4), dtype=f64, device=device),
            torch.zeros((0, 4, 4), dtype=f64, device=device),
            torch.zeros(0, dtype=f64, device=device),
            torch.zeros(0, dtype=torch.int64, device=device),
        )


def _class_scores(output: HeadOutput, classes: tuple[int, ...] | None) -> tuple[Tensor, Tensor]:
    """(B, A) scores and labels, the official way (obj * best class probability)."""
    cls_prob = output.cls_logits.sigmoid()
    num_classes = cls_prob.shape[-1]
    if classes is not None:
        bad = [c for c in classes if c >= num_classes]
        if bad:
            raise ValueError(f"classes {bad} out of range for a {num_classes}-class model")
        subset = torch.as_tensor(classes, dtype=torch.int64, device=cls_prob.device)
        conf, idx = cls_prob.index_select(-1, subset).max(dim=-1)
        labels = subset[idx]
    else:
        conf, labels = cls_prob.max(dim=-1)
    return output.obj_logits.sigmoid() * conf, labels


def _fuse_image(
    means: Tensor, covs: Tensor, scores: Tensor, labels: Tensor, config: PostprocessConfig
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    centres = batched_nms(means, scores, labels, config.nms_iou_threshold)
    if config.fusion == "none":
        return means[centres], covs[centres], scores[centres], labels[centres]
    membership = (box_iou(means[centres], means) > config.cluster_iou_threshold) & (
        labels[centres][:, None] == labels[None, :]
    )
    membership[torch.arange(centres.shape[0], device=means.device), centres] = True
    fuse = fuse_ifci if config.fusion == "ifci" else fuse_bayesian
    fused_mean, fused_cov = fuse(means, covs, membership)
    # a fused mean that breaks xyxy order (possible in theory for very different members)
    # falls back to the centre's own distribution
    bad = (fused_mean[:, 2:] < fused_mean[:, :2]).any(dim=1) | ~torch.isfinite(fused_mean).all(1)
    if bool(bad.any()):
        logger.warning("%d fused box(es) were degenerate; kept the cluster centre", int(bad.sum()))
        fused_mean = torch.where(bad[:, None], means[centres], fused_mean)
        fused_cov = torch.where(bad[:, None, None], covs[centres], fused_cov)
    return fused_mean, fused_cov, scores[centres], labels[centres]


def postprocess(
    output: HeadOutput,
    geometries: Sequence[LetterboxGeometry],
    config: PostprocessConfig | None = None,
) -> list[ImageResult]:
    """Turn a batch of head outputs into per-image Gaussian detections.

    Parameters
    ----------
    output : HeadOutput
        Raw head outputs for B images (``reg``, ``logvar`` ``(B, A, 4)`` ...).
    geometries : sequence of LetterboxGeometry
        One per image: how it was letterboxed (see :mod:`probyolox.letterbox`).
    config : PostprocessConfig, optional
        Thresholds and methods; defaults to ``PostprocessConfig()``.

    Returns
    -------
    list of ImageResult
        Per image, detections sorted by descending score (ties by anchor index), in
        original-image pixels.
    """
    config = PostprocessConfig() if config is None else config
    batch = output.reg.shape[0]
    if len(geometries) != batch:
        raise ValueError(f"got {len(geometries)} geometries for a batch of {batch}")
    scores, labels = _class_scores(output, config.classes)
    keep = scores >= config.score_threshold
    device = output.reg.device
    results = []
    for b in range(batch):
        idx = keep[b].nonzero(as_tuple=True)[0]
        if idx.numel() == 0:
            results.append(ImageResult.empty(device))
            continue
        reg = output.reg[b, idx].double()
        logvar = output.logvar[b, idx].double()
        grids = output.grids[idx].double()
        strides = output.strides[idx].double()
        if config.covariance == "closed_form":
            means, covs = box_moments_closed_form(reg, logvar, grids, strides)
        else:
            generator = torch.Generator(device=device).manual_seed(config.seed)
            means, covs = box_moments_monte_carlo(
                reg, logvar, grids, strides, num_samples=config.num_samples, generator=generator
            )
        fused = _fuse_image(means, covs, scores[b, idx].double(), labels[b, idx], config)
        geometry = geometries[b]
        covariances = geometry.covariances_to_original(fused[1])
        if config.covariance_scale is not None:
            # post-hoc calibration on the outputs: a diagonal D commutes with the rescale
            d = torch.tensor(config.covariance_scale, dtype=covariances.dtype, device=device)
            covariances = covariances * (d[:, None] * d[None, :]).sqrt()
        results.append(
            ImageResult(
                boxes=geometry.boxes_to_original(fused[0]),
                covariances=covariances,
                scores=fused[2],
                labels=fused[3],
            )
        )
    return results

"""The Prob-YOLOX training criterion: SimOTA, BCE, Energy Score and Sample-IoU (SPEC 8).

Per image, :func:`~probyolox.train.simota.simota_assign` picks the positive anchors. Then,
over the positives of the whole batch at once (vectorised over positives and samples):

* **objectness**: BCE-with-logits over every anchor, target 1 on positives (YOLOX);
* **classes**: BCE-with-logits on positives, target ``onehot * IoU(pred, gt)`` (YOLOX);
* **box term** (weight 5): Sample-IoU, the energy score with the distance
  ``1 - IoU(b_m, b*)**p`` between decoded delta samples ``b_m`` and the gt box (paper,
  replaces YOLOX's IoU loss), or YOLOX's ``1 - IoU**2`` on the mean box;
* **regression term**: the Energy Score of the delta distribution against the gt deltas
  (paper, Euclidean; the released L1 form as an option; replaces YOLOX's L1 loss), the
  Gaussian NLL (ablation) or YOLOX's L1 loss;

each summed over positives and divided by the number of positives, which under
``DistributedDataParallel`` is the number over *all* processes divided by their count, so
the averaged gradient equals the single-process gradient of the joined batch.

The energy score of ``N(mu, diag(exp(logvar)))`` against ``z*`` is estimated with M
reparameterised samples ``z_m = mu + exp(logvar / 2) eps_m`` (Harakeh & Waslander, ICLR
2021; Gneiting & Raftery 2007):

    ES = 1/M sum_m d(z_m, z*) - 1/(2 (M - 1)) sum_{m<M} d(z_m, z_{m+1}),

an unbiased estimate of ``E d(Z, z*) - 1/2 E d(Z, Z')`` (consecutive pairs are independent
draws). The standard-normal draws of an image come from a generator seeded with a value
derived from ``(seed, iteration, dataset index)`` (:func:`noise_seed`), so they do not
depend on how a batch is split over processes.

The from-samples estimators live in :mod:`probyolox.losses` (``energy_score_loss`` and
``sample_iou_loss`` there draw their own noise from one generator for the whole call, which
would make the draws depend on how a batch is split over processes); this module feeds
them the per-image draws and re-exports them.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from ..boxdist import decode_boxes
from ..losses import (
    SAMPLE_LOG_SIZE_CLAMP,
    energy_score_from_samples,
    paired_iou,
    reparameterize,
    sample_iou_from_samples,
)
from ..models.head import HeadOutput
from .config import LossConfig
from .simota import simota_assign

__all__ = [
    "DELTA_LOG_EPS",
    "SAMPLE_LOG_SIZE_CLAMP",
    "LossResult",
    "ProbYOLOXCriterion",
    "encode_deltas",
    "energy_score_from_samples",
    "gaussian_nll",
    "noise_seed",
    "paired_iou",
    "reparameterize",
    "sample_iou_from_samples",
    "standard_normal_draws",
]

#: ``log(w / stride + eps)`` of the delta target (YOLOX ``get_l1_target``: 1e-8).
DELTA_LOG_EPS = 1e-8
_LOG_2PI = math.log(2.0 * math.pi)


def noise_seed(seed: int, iteration: int, index: int) -> int:
    """A 63-bit seed for the loss draws of one image at one iteration.

    A hash of ``(seed, iteration, index)``, so seeds of neighbouring iterations and images
    are unrelated.

    Examples
    --------
    >>> noise_seed(0, 1, 2) == noise_seed(0, 1, 2) != noise_seed(0, 2, 1)
    True
    """
    digest = hashlib.blake2b(f"{seed}:{iteration}:{index}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") >> 1


def standard_normal_draws(
    counts: Sequence[int],
    num_samples: int,
    seeds: Sequence[int],
    *,
    dim: int = 4,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> Tensor:
    """Standard-normal draws for groups of rows, each group from its own seeded generator.

    Parameters
    ----------
    counts : sequence of int
        Rows per group (positives per image).
    num_samples : int
        M samples per row.
    seeds : sequence of int
        One seed per group.
    dim : int
        Dimension of a draw (4 deltas).

    Returns
    -------
    Tensor[sum(counts), M, dim]
        Drawn on the CPU (reproducible on every device), then moved to `device`.
    """
    if len(counts) != len(seeds):
        raise ValueError(f"got {len(counts)} counts for {len(seeds)} seeds")
    parts = [
        torch.randn(
            (int(n), num_samples, dim),
            generator=torch.Generator().manual_seed(int(s)),
            dtype=dtype,
        )
        for n, s in zip(counts, seeds, strict=True)
    ]
    out = torch.cat(parts) if parts else torch.zeros((0, num_samples, dim), dtype=dtype)
    return out.to(device) if device is not None else out


def gaussian_nll(mu: Tensor, logvar: Tensor, target: Tensor) -> Tensor:
    """Negative log-likelihood of `target` under ``N(mu, diag(exp(logvar)))``, per row.

    ``0.5 * sum_d (logvar_d + (t_d - mu_d)^2 exp(-logvar_d) + log(2 pi))``, nats;
    Tensor[N, D] inputs -> Tensor[N].
    """
    return 0.5 * (logvar + (target - mu).square() * torch.exp(-logvar) + _LOG_2PI).sum(dim=-1)


def encode_deltas(boxes: Tensor, grids: Tensor, strides: Tensor) -> Tensor:
    """Inverse of the YOLOX decoding: xyxy boxes -> target deltas at the given anchors.

    ``dx = cx / s - gx``, ``dw = log(w / s + 1e-8)`` (YOLOX ``get_l1_target``);
    Tensor[N, 4], Tensor[N, 2], Tensor[N] -> Tensor[N, 4].
    """
    s = strides.unsqueeze(-1)
    centre = 0.5 * (boxes[..., :2] + boxes[..., 2:]) / s - grids
    size = torch.log((boxes[..., 2:] - boxes[..., :2]) / s + DELTA_LOG_EPS)
    return torch.cat([centre, size], dim=-1)


@dataclass(frozen=True)
class LossResult:
    """One evaluation of the criterion.

    Attributes
    ----------
    total : Tensor
        Scalar to back-propagate.
    terms : dict of str to float
        Weighted terms ``box``, ``regression``, ``obj``, ``cls`` (they sum to ``total``),
        and ``num_fg`` (positives of this process) and ``normalizer``.
    """

    total: Tensor
    terms: dict[str, float]


class ProbYOLOXCriterion:
    """SimOTA + BCE + Energy Score / Sample-IoU over a batch of head outputs.

    Parameters
    ----------
    config : LossConfig, optional
        Terms, weights and assignment settings.
    """

    def __init__(self, config: LossConfig | None = None) -> None:
        self.config = LossConfig() if config is None else config

    def __call__(
        self,
        output: HeadOutput,
        targets: Sequence[Tensor],
        *,
        noise_seeds: Sequence[int] | None = None,
        reduce_sum: Callable[[Tensor], Tensor] | None = None,
        world_size: int = 1,
    ) -> LossResult:
        """Evaluate the loss.

        Parameters
        ----------
        output : HeadOutput
            Raw head outputs of B images (train mode; any dtype, losses run in float32).
        targets : sequence of Tensor[K_b, 5]
            Per image ``[class, x1, y1, x2, y2]`` in network-input pixels.
        noise_seeds : sequence of int, optional
            One seed per image for the Monte-Carlo draws (see :func:`noise_seed`); default
            ``0, 1, ..., B - 1``.
        reduce_sum : callable, optional
            Sums a tensor over processes (``all_reduce``); identity when omitted.
        world_size : int
            Number of processes whose gradients DDP averages.

        Returns
        -------
        LossResult
        """
        cfg = self.config
        batch = output.reg.shape[0]
        if len(targets) != batch:
            raise ValueError(f"got {len(targets)} target tensors for a batch of {batch}")
        seeds = list(range(batch)) if noise_seeds is None else list(noise_seeds)
        if len(seeds) != batch:
            raise ValueError(f"got {len(seeds)} noise seeds for a batch of {batch}")
        reg = output.reg.float()
        logvar = output.logvar.float()
        obj = output.obj_logits.float()
        cls = output.cls_logits.float()
        grids = output.grids.float()
        strides = output.strides.float()
        num_classes = cls.shape[-1]
        with torch.no_grad():
            pred_boxes = decode_boxes(reg.detach(), grids, strides)
        fg_masks, gt_boxes, gt_classes, gt_ious, counts = [], [], [], [], []
        for b in range(batch):
            t = targets[b].to(device=reg.device, dtype=torch.float32)
            if t.ndim != 2 or t.shape[-1] != 5:
                raise ValueError(f"targets[{b}] must have shape (K, 5), got {tuple(t.shape)}")
            if t.shape[0] and (t[:, 0].min() < 0 or t[:, 0].max() >= num_classes):
                raise ValueError(
                    f"targets[{b}] has class ids outside [0, {num_classes}): "
                    f"{sorted(set(t[:, 0].long().tolist()))}"
                )
            a = simota_assign(
                pred_boxes[b],
                obj[b].detach(),
                cls[b].detach(),
                grids,
                strides,
                t[:, 1:],
                t[:, 0].long(),
                center_radius=cfg.center_radius,
                candidate_topk=cfg.candidate_topk,
                iou_cost_weight=cfg.iou_cost_weight,
                outside_cost=cfg.outside_cost,
            )
            fg_masks.append(a.fg_mask)
            gt_boxes.append(t[a.matched_gt, 1:])
            gt_classes.append(t[a.matched_gt, 0].long())
            gt_ious.append(a.matched_iou)
            counts.append(int(a.fg_mask.sum()))
        fg = torch.stack(fg_masks)  # (B, A)
        anchor = fg.nonzero()[:, 1]
        box_t = torch.cat(gt_boxes)
        cls_t = F.one_hot(torch.cat(gt_classes), num_classes).float() * torch.cat(gt_ious)[:, None]
        num_fg = float(sum(counts))
        total_fg = torch.tensor(num_fg, device=reg.device)
        if reduce_sum is not None:
            total_fg = reduce_sum(total_fg)
        normalizer = max(float(total_fg), 1.0) / world_size

        mu, lv = reg[fg], logvar[fg]  # (N, 4)
        g, s = grids[anchor], strides[anchor]
        delta_t = encode_deltas(box_t, g, s)
        eps = None
        if cfg.regression == "energy_score" or cfg.box_loss == "sample_iou":
            eps = standard_normal_draws(counts, cfg.num_samples, seeds, device=reg.device)
            samples = reparameterize(mu, lv, eps)
        if cfg.box_loss == "sample_iou":
            box_terms = sample_iou_from_samples(samples, box_t, g, s, iou_power=cfg.iou_power)
        else:
            box_terms = 1.0 - paired_iou(decode_boxes(mu, g, s), box_t) ** 2
        if cfg.regression == "energy_score":
            reg_terms = energy_score_from_samples(samples, delta_t, norm=cfg.es_norm)
        elif cfg.regression == "nll":
            reg_terms = gaussian_nll(mu, lv, delta_t)
        else:
            reg_terms = (mu - delta_t).abs().sum(dim=-1)
        obj_sum = F.binary_cross_entropy_with_logits(obj, fg.float(), reduction="sum")
        cls_sum = F.binary_cross_entropy_with_logits(cls[fg], cls_t, reduction="sum")
        parts = {
            "box": cfg.box_weight * box_terms.sum() / normalizer,
            "regression": cfg.regression_weight * reg_terms.sum() / normalizer,
            "obj": cfg.obj_weight * obj_sum / normalizer,
            "cls": cfg.cls_weight * cls_sum / normalizer,
        }
        total = parts["box"] + parts["regression"] + parts["obj"] + parts["cls"]
        terms = {k: float(v.detach()) for k, v in parts.items()}
        terms.update(num_fg=num_fg, normalizer=normalizer)
        return LossResult(total=total, terms=terms)

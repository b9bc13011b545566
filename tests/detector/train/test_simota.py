"""SimOTA: golden cases and a differential test against a loop transcription of YOLOX."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

import torch.nn.functional as F  # noqa: E402

from probyolox.models.head import anchor_points  # noqa: E402
from probyolox.nms import box_iou  # noqa: E402
from probyolox.train.simota import _class_cost, candidate_masks, simota_assign  # noqa: E402


def reference_simota(pred, obj, cls, grids, strides, gt, gt_cls, radius=2.5):
    """YOLOX get_assignments + dynamic_k_matching, transcribed loop by loop (xyxy boxes)."""
    in_box, in_centre = candidate_masks(gt, grids, strides, center_radius=radius)
    fg_mask = (in_box.any(0)) | (in_centre.any(0))
    both = in_box[:, fg_mask] & in_centre[:, fg_mask]
    p = pred[fg_mask]
    ious = box_iou(gt, p)
    num_gt, num_cand = gt.shape[0], p.shape[0]
    onehot = F.one_hot(gt_cls, cls.shape[1]).float()[:, None].repeat(1, num_cand, 1)
    probs = (cls[fg_mask].sigmoid()[None].repeat(num_gt, 1, 1)
             * obj[fg_mask].sigmoid()[None, :, None].repeat(num_gt, 1, 1)).sqrt()  # fmt: skip
    cls_cost = F.binary_cross_entropy(probs, onehot, reduction="none").sum(-1)
    cost = cls_cost + 3.0 * -torch.log(ious + 1e-8) + 100000.0 * (~both)
    matching = torch.zeros_like(cost, dtype=torch.uint8)
    topk = min(10, num_cand)
    ks = torch.clamp(torch.topk(ious, topk, dim=1).values.sum(1).int(), min=1)
    for g in range(num_gt):
        _, pos = torch.topk(cost[g], k=int(ks[g]), largest=False)
        matching[g][pos] = 1
    multi = matching.sum(0) > 1
    if multi.sum() > 0:
        _, argmin = torch.min(cost[:, multi], dim=0)
        matching[:, multi] *= 0
        matching[argmin, multi] = 1
    fg_in = matching.sum(0) > 0
    out = fg_mask.clone()
    out[fg_mask.clone()] = fg_in
    matched = matching[:, fg_in].argmax(0)
    return out, matched, (matching * ious).sum(0)[fg_in]


def random_case(seed: int, num_gt: int, num_classes: int = 3):
    gen = torch.Generator().manual_seed(seed)
    grids, strides = anchor_points([(8, 8), (4, 4), (2, 2)], (8, 16, 32), dtype=torch.float32,
                                   device=torch.device("cpu"))  # fmt: skip
    a = grids.shape[0]
    centres = (grids + 0.5) * strides[:, None] + torch.randn((a, 2), generator=gen) * 3
    wh = strides[:, None] * torch.exp(torch.randn((a, 2), generator=gen) * 0.5) * 2
    pred = torch.cat([centres - wh / 2, centres + wh / 2], 1)
    obj = torch.randn(a, generator=gen)
    cls = torch.randn((a, num_classes), generator=gen)
    xy = torch.rand((num_gt, 2), generator=gen) * 48
    size = 6 + torch.rand((num_gt, 2), generator=gen) * 30
    gt = torch.cat([xy, (xy + size).clamp(max=64)], 1)
    gt_cls = torch.randint(0, num_classes, (num_gt,), generator=gen)
    return pred, obj, cls, grids, strides, gt, gt_cls


@pytest.mark.parametrize("seed", range(12))
def test_simota_matches_the_yolox_loop(seed: int) -> None:
    case = random_case(seed, num_gt=1 + seed % 5)
    got = simota_assign(*case)
    fg, matched, ious = reference_simota(*case)
    assert torch.equal(got.fg_mask, fg)
    assert torch.equal(got.matched_gt, matched)
    torch.testing.assert_close(got.matched_iou, ious)


def test_class_cost_identity_matches_bce() -> None:
    gen = torch.Generator().manual_seed(0)
    cls = torch.randn((7, 5), generator=gen) * 4
    obj = torch.randn(7, generator=gen) * 4
    gt_cls = torch.tensor([0, 4, 2])
    p = (cls.sigmoid() * obj.sigmoid()[:, None]).sqrt()
    onehot = F.one_hot(gt_cls, 5).float()[:, None].expand(3, 7, 5)
    expected = F.binary_cross_entropy(p[None].expand(3, 7, 5), onehot, reduction="none").sum(-1)
    torch.testing.assert_close(_class_cost(cls, obj, gt_cls), expected, rtol=1e-5, atol=1e-5)


def test_golden_single_gt() -> None:
    grids = torch.tensor([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    strides = torch.full((3,), 8.0)
    gt = torch.tensor([[0.0, 0.0, 16.0, 8.0]])
    # anchors 0 and 1 have their centres (4, 4) and (12, 4) in the box; anchor 2 is far.
    # IoUs 1 and 0.5 -> k = int(1.5) = 1 -> the exact box wins
    pred = torch.tensor([[0.0, 0.0, 16.0, 8.0], [8.0, 0.0, 16.0, 8.0], [40.0, 40, 48, 48]])
    a = simota_assign(
        pred, torch.zeros(3), torch.zeros(3, 1), grids, strides, gt, torch.tensor([0])
    )
    assert a.fg_mask.tolist() == [True, False, False]
    assert a.matched_gt.tolist() == [0] and a.matched_iou.tolist() == [1.0]


def test_dynamic_k_grows_with_overlap() -> None:
    grids = torch.tensor([[float(i), 0.0] for i in range(4)])
    strides = torch.full((4,), 8.0)
    gt = torch.tensor([[0.0, 0.0, 32.0, 8.0]])
    pred = gt.repeat(4, 1)  # four perfect predictions: top IoUs sum to 4 -> k = 4
    a = simota_assign(
        pred, torch.zeros(4), torch.zeros(4, 1), grids, strides, gt, torch.tensor([0])
    )
    assert a.fg_mask.all() and a.matched_gt.tolist() == [0, 0, 0, 0]


def test_an_anchor_claimed_twice_keeps_its_cheapest_gt() -> None:
    grids = torch.tensor([[0.0, 0.0]])
    strides = torch.tensor([8.0])
    gt = torch.tensor([[0.0, 0.0, 8.0, 8.0], [0.0, 0.0, 8.0, 16.0]])
    pred = torch.tensor([[0.0, 0.0, 8.0, 8.0]])  # IoU 1 with gt 0, 0.5 with gt 1
    a = simota_assign(
        pred, torch.zeros(1), torch.zeros(1, 1), grids, strides, gt, torch.tensor([0, 0])
    )
    assert a.fg_mask.tolist() == [True] and a.matched_gt.tolist() == [0]


def test_empty_cases() -> None:
    grids = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
    strides = torch.full((2,), 8.0)
    pred = torch.tensor([[0.0, 0.0, 8.0, 8.0], [8.0, 0.0, 16.0, 8.0]])
    none = simota_assign(pred, torch.zeros(2), torch.zeros(2, 1), grids, strides,
                         torch.zeros((0, 4)), torch.zeros(0, dtype=torch.int64))  # fmt: skip
    assert none.fg_mask.tolist() == [False, False] and none.matched_gt.shape == (0,)
    far = simota_assign(pred, torch.zeros(2), torch.zeros(2, 1), grids, strides,
                        torch.tensor([[500.0, 500, 520, 540]]), torch.tensor([0]))  # fmt: skip
    assert not far.fg_mask.any() and far.matched_iou.shape == (0,)

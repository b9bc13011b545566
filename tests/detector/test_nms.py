from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.nms import batched_nms, box_iou, nms  # noqa: E402


def _iou_scalar(a: list[float], b: list[float]) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _brute_force_nms(boxes: list, scores: list, groups: list, thr: float) -> list[int]:
    """Textbook greedy NMS: repeatedly take the best remaining box, drop its overlaps."""
    remaining = list(range(len(boxes)))
    keep = []
    while remaining:
        best = max(remaining, key=lambda i: (scores[i], -i))  # ties: lower index first
        keep.append(best)
        remaining = [
            j
            for j in remaining
            if j != best
            and not (groups[j] == groups[best] and _iou_scalar(boxes[best], boxes[j]) > thr)
        ]
    return keep


def _random_boxes(rng: np.random.Generator, n: int) -> np.ndarray:
    centres = rng.uniform(0, 60, (n, 2))  # crowded: many overlaps
    sizes = rng.uniform(5, 30, (n, 2))
    return np.concatenate([centres - sizes / 2, centres + sizes / 2], 1)


def test_box_iou_golden_and_against_loop() -> None:
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]], dtype=torch.float64)
    b = torch.tensor([[1.0, 0.0, 3.0, 2.0], [5.0, 5.0, 6.0, 6.0], [0.0, 0.0, 2.0, 2.0]])
    # overlap 1x2 = 2, union 4 + 4 - 2 = 6
    torch.testing.assert_close(box_iou(a, b.double()), torch.tensor([[1 / 3, 0.0, 1.0]]).double())
    rng = np.random.default_rng(0)
    x, y = _random_boxes(rng, 15), _random_boxes(rng, 9)
    got = box_iou(torch.tensor(x), torch.tensor(y)).numpy()
    ref = [[_iou_scalar(list(p), list(q)) for q in y] for p in x]
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    zero = torch.tensor([[1.0, 1.0, 1.0, 1.0]], dtype=torch.float64)
    assert box_iou(zero, zero).item() == 0.0  # empty union -> 0, not NaN


@pytest.mark.parametrize("threshold", [0.0, 0.3, 0.5, 0.7, 0.9, 1.0])
def test_batched_nms_matches_brute_force(threshold: float) -> None:
    rng = np.random.default_rng(42)
    for trial in range(20):
        n = int(rng.integers(1, 60))
        boxes = _random_boxes(rng, n)
        scores = np.round(rng.uniform(0, 1, n), 1)  # many ties
        groups = rng.integers(0, 3, n)
        got = batched_nms(
            torch.tensor(boxes), torch.tensor(scores), torch.tensor(groups), threshold
        ).tolist()
        ref = _brute_force_nms(boxes.tolist(), scores.tolist(), groups.tolist(), threshold)
        assert got == ref, (trial, threshold)


def test_nms_strict_threshold_and_class_awareness() -> None:
    boxes = torch.tensor([[0.0, 0, 10, 10], [0.0, 0, 10, 5], [0.0, 0, 10, 10]], dtype=torch.float64)
    scores = torch.tensor([0.9, 0.8, 0.7], dtype=torch.float64)
    # IoU(0, 1) = 0.5 exactly: not suppressed at 0.5 (strict), suppressed at 0.49
    assert nms(boxes, scores, 0.5).tolist() == [0, 1]
    assert nms(boxes, scores, 0.49).tolist() == [0]
    # the duplicate of box 0 survives when it is another class
    labels = torch.tensor([0, 0, 1])
    assert batched_nms(boxes, scores, labels, 0.49).tolist() == [0, 2]


def test_nms_empty_and_errors() -> None:
    empty = torch.zeros((0, 4), dtype=torch.float64)
    assert batched_nms(empty, torch.zeros(0), torch.zeros(0, dtype=torch.int64), 0.5).numel() == 0
    with pytest.raises(ValueError, match=r"boxes must have shape \(N, 4\)"):
        nms(torch.zeros(4), torch.zeros(1), 0.5)
    with pytest.raises(ValueError, match=r"scores and groups must have shape \(2,\)"):
        nms(torch.zeros((2, 4)), torch.zeros(3), 0.5)
    with pytest.raises(ValueError, match=r"iou_threshold must be in \[0, 1\]"):
        nms(torch.zeros((2, 4)), torch.zeros(2), 1.5)

from __future__ import annotations

import numpy as np
import pytest

from probyolox.metrics import average_precision


def test_golden_ap() -> None:
    gt = {1: np.array([[0.0, 0, 10, 10], [20, 0, 30, 10]]), 2: np.array([[0.0, 0, 10, 10]])}
    dets = [
        (
            1,
            np.array([[0.0, 0, 10, 10], [50, 50, 60, 60], [20, 0, 30, 10]]),
            np.array([0.9, 0.8, 0.7]),
        ),
        (2, np.array([[0.0, 0, 10, 10]]), np.array([0.6])),
    ]
    # ranking: TP (p 1, r 1/3), FP (1/2, 1/3), TP (2/3, 2/3), TP (3/4, 1)
    # envelope: 1 on (0, 1/3], 3/4 on (1/3, 1]  -> AP = 1/3 + 2/3 * 3/4 = 0.8333
    result = average_precision(dets, gt)
    assert result.ap == pytest.approx(1 / 3 + 2 / 3 * 3 / 4)
    assert result.num_gt == 3 and result.num_det == 4


def test_duplicates_are_false_positives_and_perfect_is_one() -> None:
    gt = {1: np.array([[0.0, 0, 10, 10]])}
    perfect = average_precision([(1, gt[1], np.array([0.5]))], gt)
    assert perfect.ap == 1.0
    dup = average_precision([(1, np.repeat(gt[1], 2, 0), np.array([0.9, 0.8]))], gt)
    assert dup.ap == 1.0 and dup.precision.tolist() == [1.0, 0.5]
    shifted = np.array([[6.0, 0, 16, 10]])  # IoU 4/16 = 0.25
    assert average_precision([(1, shifted, np.array([0.9]))], gt).ap == 0.0
    assert average_precision([(1, shifted, np.array([0.9]))], gt, iou_threshold=0.2).ap == 1.0


def test_ignored_ground_truth() -> None:
    gt = {1: np.array([[0.0, 0, 10, 10], [20, 0, 30, 10]])}
    ignore = {1: np.array([False, True])}
    dets = [(1, gt[1], np.array([0.9, 0.95]))]
    result = average_precision(dets, gt, ignore=ignore)
    assert result.num_gt == 1 and result.num_det == 1 and result.ap == 1.0


def test_matches_pycocotools_ap50() -> None:
    coco = pytest.importorskip("pycocotools.coco")
    cocoeval = pytest.importorskip("pycocotools.cocoeval")
    rng = np.random.default_rng(0)
    gt, dets, images, anns, results = {}, [], [], [], []
    for frame in range(1, 21):
        xy = rng.uniform(0, 400, (5, 2))
        g = np.concatenate([xy, xy + rng.uniform(20, 80, (5, 2))], 1)
        noisy = g[:4] + rng.normal(0, 6, (4, 4))  # 4 of 5 found, roughly
        xy = rng.uniform(0, 400, (2, 2))
        spurious = np.concatenate([xy, xy + rng.uniform(20, 80, (2, 2))], 1)
        d = np.concatenate([noisy, spurious])
        d[:, 2:] = np.maximum(d[:, 2:], d[:, :2] + 1)
        s = rng.uniform(0, 1, len(d))
        gt[frame] = g
        dets.append((frame, d, s))
        images.append({"id": frame, "width": 640, "height": 480})
        for k, b in enumerate(g):
            w, h = b[2] - b[0], b[3] - b[1]
            anns.append({"id": frame * 10 + k, "image_id": frame, "category_id": 1, "iscrowd": 0,
                         "bbox": [b[0], b[1], w, h], "area": w * h})  # fmt: skip
        for b, sc in zip(d, s, strict=True):
            results.append({"image_id": frame, "category_id": 1, "score": float(sc),
                            "bbox": [b[0], b[1], b[2] - b[0], b[3] - b[1]]})  # fmt: skip
    truth = coco.COCO()
    truth.dataset = {"images": images, "annotations": anns, "categories": [{"id": 1}]}
    truth.createIndex()
    evaluator = cocoeval.COCOeval(truth, truth.loadRes(results), "bbox")
    evaluator.params.iouThrs = np.array([0.5])
    evaluator.params.maxDets = [100, 100, 100]
    evaluator.params.areaRng = [[0, 1e10]] * 4
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        evaluator.evaluate()
        evaluator.accumulate()
    precision = evaluator.eval["precision"][0, :, 0, 0, -1]  # 101 recall points
    ours = average_precision(dets, gt)
    # COCO samples the same envelope at 101 recall points
    recall_points = np.linspace(0, 1, 101)
    mrec = np.concatenate([[0.0], ours.recall, [1.0]])
    mpre = np.maximum.accumulate(np.concatenate([[0.0], ours.precision, [0.0]])[::-1])[::-1]
    idx = np.searchsorted(mrec[1:-1], recall_points, side="left")
    inside = idx < len(ours.precision)
    sampled = np.where(inside, mpre[1:-1][np.minimum(idx, len(ours.precision) - 1)], 0.0)
    np.testing.assert_allclose(sampled, np.maximum(precision, 0), atol=1e-12)

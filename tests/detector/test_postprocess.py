from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import PostprocessConfig, to_detections  # noqa: E402
from probyolox.boxdist import box_moments_closed_form  # noqa: E402
from probyolox.letterbox import LetterboxGeometry  # noqa: E402
from probyolox.models.head import HeadOutput  # noqa: E402
from probyolox.nms import box_iou  # noqa: E402
from probyolox.postprocess import postprocess  # noqa: E402
from utrack_core import Detections  # noqa: E402
from utrack_core.errors import UtrackError  # noqa: E402

F64 = torch.float64
# network input 64x64 of a 128x128 image: boxes double, covariances x4 on the way back
GEOMETRY = LetterboxGeometry((128, 128), (64, 64), (64, 64))


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


def _scene(batch: int = 1) -> HeadOutput:
    """Five anchors at stride 8 (see the comments for what each one is)."""
    reg = torch.tensor(
        [
            [0.0, 0.0, 1.0, 1.0],  # 0: class 0, score 0.9
            [0.02, 0.0, 1.0, 1.0],  # 1: class 0, 0.8, IoU > 0.9 with 0 -> same cluster
            [0.0, 0.0, 1.0, 1.0],  # 2: class 1, 0.85, same box as 0 -> kept (class-aware)
            [0.0, 0.0, 1.0, 0.75],  # 3: class 0, 0.7, IoU 0.78 with 0 -> suppressed, no member
            [3.0, 3.0, 1.0, 1.0],  # 4: class 0, score 0.005 -> below the threshold
        ]
    )
    cls = torch.full((5, 2), -12.0)
    for anchor, (label, p) in enumerate([(0, 0.9), (0, 0.8), (1, 0.85), (0, 0.7), (0, 0.005)]):
        cls[anchor, label] = _logit(p)
    logvar = torch.tensor([[-3.0] * 4, [-1.5, -1.5, -3.0, -3.0]] + [[-3.0] * 4] * 3)
    return HeadOutput(
        reg=reg.repeat(batch, 1, 1),
        logvar=logvar.repeat(batch, 1, 1),
        obj_logits=torch.full((batch, 5), 30.0),
        cls_logits=cls.repeat(batch, 1, 1),
        grids=torch.full((5, 2), 4.0),
        strides=torch.full((5,), 8.0),
    )


def _moments(anchor: int) -> tuple[torch.Tensor, torch.Tensor]:
    out = _scene()
    return box_moments_closed_form(
        out.reg[0, anchor].double(),
        out.logvar[0, anchor].double(),
        out.grids[anchor].double(),
        out.strides[anchor].double(),
    )


def test_scene_is_what_the_comments_say() -> None:
    boxes = torch.stack([_moments(i)[0] for i in range(4)])
    iou = box_iou(boxes, boxes)
    assert iou[0, 1] > 0.9 and 0.7 < iou[0, 3] < 0.9


def test_nms_clusters_fusion_and_rescale() -> None:
    result = postprocess(_scene(), [GEOMETRY], PostprocessConfig())[0]
    assert result.labels.tolist() == [0, 1]
    assert result.scores.tolist() == pytest.approx([0.9, 0.85])
    assert result.boxes.dtype == F64 and result.covariances.dtype == F64
    # label 1: a one-member cluster -> its own distribution, rescaled (x2 boxes, x4 covs)
    mean2, cov2 = _moments(2)
    torch.testing.assert_close(result.boxes[1], 2 * mean2)
    torch.testing.assert_close(result.covariances[1], 4 * cov2)
    # label 0: anchors 0 and 1 fused; the fused box moves towards the (more certain) centre
    mean0, _ = _moments(0)
    mean1, _ = _moments(1)
    fused = result.boxes[0] / 2
    assert not torch.allclose(fused, mean0)
    assert ((fused - mean0).abs() <= (mean1 - mean0).abs() + 1e-12).all()


def test_plain_nms_and_bayesian_options() -> None:
    plain = postprocess(_scene(), [GEOMETRY], PostprocessConfig(fusion="none"))[0]
    mean0, cov0 = _moments(0)
    torch.testing.assert_close(plain.boxes[0], 2 * mean0)
    torch.testing.assert_close(plain.covariances[0], 4 * cov0)
    bayes = postprocess(_scene(), [GEOMETRY], PostprocessConfig(fusion="bayesian"))[0]
    ifci = postprocess(_scene(), [GEOMETRY], PostprocessConfig())[0]
    # the product of Gaussians is more confident than covariance intersection
    diff = ifci.covariances[0] - bayes.covariances[0]
    assert torch.linalg.eigvalsh(diff).min() > -1e-9


def test_class_subset_and_threshold() -> None:
    only_1 = postprocess(_scene(), [GEOMETRY], PostprocessConfig(classes=(1,)))[0]
    assert only_1.labels.tolist() == [1]
    none = postprocess(_scene(), [GEOMETRY], PostprocessConfig(score_threshold=0.95))[0]
    assert none.boxes.shape == (0, 4) and none.covariances.shape == (0, 4, 4)
    with pytest.raises(ValueError, match="out of range for a 2-class model"):
        postprocess(_scene(), [GEOMETRY], PostprocessConfig(classes=(5,)))


def test_monte_carlo_is_deterministic_and_batch_independent() -> None:
    config = PostprocessConfig(covariance="monte_carlo", num_samples=400, seed=3)
    one = postprocess(_scene(1), [GEOMETRY], config)[0]
    two = postprocess(_scene(2), [GEOMETRY, GEOMETRY], config)
    for res in two:
        assert torch.equal(res.boxes, one.boxes) and torch.equal(res.covariances, one.covariances)
    closed = postprocess(_scene(), [GEOMETRY], PostprocessConfig())[0]
    torch.testing.assert_close(one.boxes, closed.boxes, rtol=0, atol=1.0)


def test_geometry_count_error() -> None:
    with pytest.raises(ValueError, match="got 2 geometries for a batch of 1"):
        postprocess(_scene(), [GEOMETRY, GEOMETRY])


def test_adapter_returns_validated_numpy_detections() -> None:
    result = postprocess(_scene(), [GEOMETRY], PostprocessConfig())[0]
    dets = to_detections(result)
    assert isinstance(dets, Detections) and len(dets) == 2
    assert dets.boxes.dtype == np.float64 and dets.labels.dtype == np.int64
    assert dets.covariances.shape == (2, 4, 4)
    np.testing.assert_array_equal(dets.boxes, result.boxes.numpy())
    empty = to_detections(
        postprocess(_scene(), [GEOMETRY], PostprocessConfig(score_threshold=1.0))[0]
    )
    assert len(empty) == 0 and empty.covariances.shape == (0, 4, 4)


@pytest.mark.parametrize("fusion", ["none", "ifci", "bayesian"])
@pytest.mark.parametrize("covariance", ["closed_form", "monte_carlo"])
def test_adapter_trusted_output_passes_the_constructor_unchanged(
    fusion: str, covariance: str
) -> None:
    # to_detections skips validation (Detections.trusted): its arrays must satisfy every
    # rule the validating constructor checks, without any repair.
    config = PostprocessConfig(fusion=fusion, covariance=covariance, num_samples=200)
    dets = to_detections(postprocess(_scene(2), [GEOMETRY, GEOMETRY], config)[1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a symmetrised or clipped covariance warns
        checked = Detections(boxes=dets.boxes, scores=dets.scores, labels=dets.labels,
                             covariances=dets.covariances)
    assert len(dets) > 0 and checked.equals(dets)


def test_adapter_non_finite_output_gets_the_constructor_error() -> None:
    result = postprocess(_scene(), [GEOMETRY], PostprocessConfig())[0]
    covs = result.covariances.clone()
    covs[1, 2, 2] = float("inf")
    bad = type(result)(boxes=result.boxes, covariances=covs, scores=result.scores,
                       labels=result.labels)
    with pytest.raises(UtrackError, match=r"covariances contain NaN or inf \(row 1\)"):
        to_detections(bad)

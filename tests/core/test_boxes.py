"""Box formats, conversions and their covariance twins, area, IoU, GIoU, clipping."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utrack_core import UtrackError
from utrack_core.boxes import (
    _FORMATS,
    box_area,
    box_giou,
    box_iou,
    clip_boxes,
    conversion_jacobian,
    convert_box_covariances,
    convert_boxes,
)

FORMATS: tuple[str, ...] = _FORMATS
LINEAR = ("xyxy", "xywh", "cxcywh")
PAIRS = list(itertools.product(FORMATS, FORMATS))
EMPTY_SHAPES = [(0, 0), (0, 3), (2, 0)]

# xyxy mean boxes for the linearisation tests (w, h of 60 x 120 and 8 x 4 pixels)
MEANS = np.array([[100.0, 200.0, 160.0, 320.0], [3.0, 4.0, 11.0, 8.0]])


def _random_boxes(rng: np.random.Generator, n: int, scale: float = 100.0) -> np.ndarray:
    xy = rng.uniform(0, scale, size=(n, 2))
    wh = rng.uniform(0, scale / 2, size=(n, 2))
    return np.hstack([xy, xy + wh])


# ----------------------------------------------------------------------------- IoU golden
def test_iou_golden() -> None:
    a = np.array([[0.0, 0.0, 2.0, 2.0]])
    # shifted by 1: intersection 1 x 2 = 2, union 4 + 4 - 2 = 6 -> 1/3
    np.testing.assert_allclose(box_iou(a, [[1.0, 0.0, 3.0, 2.0]]), [[1 / 3]], rtol=1e-15)
    # nested: 1 x 1 inside 2 x 2 -> 1 / 4
    np.testing.assert_allclose(box_iou(a, [[0.5, 0.5, 1.5, 1.5]]), [[0.25]], rtol=1e-15)
    # touching edges and disjoint boxes -> 0; identical -> 1
    assert box_iou(a, [[2.0, 0.0, 3.0, 2.0]])[0, 0] == 0.0
    assert box_iou(a, [[5.0, 5.0, 6.0, 6.0]])[0, 0] == 0.0
    assert box_iou(a, a)[0, 0] == 1.0


def test_iou_plus_one_pixel_convention() -> None:
    # cython_bbox (ByteTrack): widths x2 - x1 + 1. [0, 0, 1, 1] and [1, 0, 2, 1] are 2 x 2
    # boxes sharing the column x = 1: intersection (1 - 1 + 1) x (1 - 0 + 1) = 2,
    # union 4 + 4 - 2 = 6 -> 1/3; with the continuous convention they only touch -> 0.
    a, b = [[0.0, 0.0, 1.0, 1.0]], [[1.0, 0.0, 2.0, 1.0]]
    np.testing.assert_allclose(box_iou(a, b, pixel_offset=1.0), [[1 / 3]], rtol=1e-15)
    assert box_iou(a, b)[0, 0] == 0.0
    # a single pixel [3, 3, 3, 3] is a 1 x 1 box under +1: IoU with itself is 1
    assert box_iou([[3.0, 3, 3, 3]], [[3.0, 3, 3, 3]], pixel_offset=1.0)[0, 0] == 1.0


def test_iou_degenerate_is_zero_not_nan() -> None:
    point = [[1.0, 1.0, 1.0, 1.0]]
    line = [[0.0, 1.0, 2.0, 1.0]]
    assert box_iou(point, point)[0, 0] == 0.0
    assert box_iou(point, [[0.0, 0.0, 2.0, 2.0]])[0, 0] == 0.0
    assert box_iou(line, line)[0, 0] == 0.0


def test_giou_golden() -> None:
    # disjoint unit squares 1 apart: IoU 0, enclosing 3 x 1 = 3, union 2 -> 0 - 1/3
    np.testing.assert_allclose(box_giou([[0.0, 0, 1, 1]], [[2.0, 0, 3, 1]]), [[-1 / 3]], rtol=1e-15)
    # diagonal neighbours: IoU 0, enclosing 2 x 2 = 4, union 2 -> -1/2
    np.testing.assert_allclose(box_giou([[0.0, 0, 1, 1]], [[1.0, 1, 2, 2]]), [[-0.5]], rtol=1e-15)
    # overlapping: IoU 1/3, enclosing 3 x 2 = 6 = union -> GIoU = IoU
    np.testing.assert_allclose(box_giou([[0.0, 0, 2, 2]], [[1.0, 0, 3, 2]]), [[1 / 3]], rtol=1e-15)
    # far apart the GIoU tends to -1: union 2, enclosing 1 x 1001 -> -(1 - 2/1001)
    np.testing.assert_allclose(
        box_giou([[0.0, 0, 1, 1]], [[1000.0, 0, 1001, 1]]), [[-(1 - 2 / 1001)]], rtol=1e-14
    )


def test_giou_degenerate() -> None:
    point = [[1.0, 1.0, 1.0, 1.0]]
    assert box_giou(point, point)[0, 0] == 0.0  # enclosing area 0: penalty 0
    # two distinct points on a diagonal: union 0, enclosing 1 -> 0 - 1
    assert box_giou(point, [[2.0, 2.0, 2.0, 2.0]])[0, 0] == -1.0


def test_iou_matches_loop_reference() -> None:
    """Vectorised against a scalar loop (torchvision's cartesian test)."""
    rng = np.random.default_rng(0)
    a, b = _random_boxes(rng, 7), _random_boxes(rng, 5)

    def iou1(p: np.ndarray, q: np.ndarray) -> tuple[float, float]:
        iw = max(0.0, min(p[2], q[2]) - max(p[0], q[0]))
        ih = max(0.0, min(p[3], q[3]) - max(p[1], q[1]))
        inter = iw * ih
        union = (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]) - inter
        cw = max(p[2], q[2]) - min(p[0], q[0])
        ch = max(p[3], q[3]) - min(p[1], q[1])
        iou = inter / union
        return iou, iou - (cw * ch - union) / (cw * ch)

    ref = np.array([[iou1(p, q) for q in b] for p in a])
    np.testing.assert_allclose(box_iou(a, b), ref[..., 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(box_giou(a, b), ref[..., 1], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("n", "m"), EMPTY_SHAPES)
def test_iou_giou_empty(n: int, m: int) -> None:
    assert box_iou(np.zeros((n, 4)), np.zeros((m, 4))).shape == (n, m)
    assert box_giou(np.zeros((n, 4)), np.zeros((m, 4))).shape == (n, m)
    assert box_iou(np.zeros((n, 4)), np.zeros((m, 4)), pixel_offset=1.0).shape == (n, m)


def test_iou_errors() -> None:
    with pytest.raises(UtrackError, match=r"boxes2 must have shape \(N, 4\), got \(4,\)"):
        box_iou(np.zeros((1, 4)), np.zeros(4))
    with pytest.raises(UtrackError, match=r"boxes1 must be xyxy with x1 <= x2"):
        box_iou([[1.0, 0, 0, 1]], np.zeros((1, 4)))
    with pytest.raises(UtrackError, match=r"boxes1 contains NaN or inf"):
        box_giou([[np.nan, 0, 0, 1]], np.zeros((1, 4)))
    with pytest.raises(UtrackError, match=r"pixel_offset must be a finite number >= 0, got -1.0"):
        box_iou(np.zeros((1, 4)), np.zeros((1, 4)), pixel_offset=-1.0)


# ----------------------------------------------------------------------------- properties
_coord = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
# Sizes are 0 (degenerate) or inside the documented range 1e-6..1e4 px; sides of 1e-176 px
# would underflow the area to 0 and be treated as zero-area boxes.
_size = st.one_of(st.just(0.0), st.floats(min_value=1e-6, max_value=1e4))
_box = st.tuples(_coord, _coord, _size, _size).map(lambda t: [t[0], t[1], t[0] + t[2], t[1] + t[3]])
_boxes = st.lists(_box, min_size=1, max_size=6)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(_boxes, _boxes)
def test_iou_giou_properties(a: list[list[float]], b: list[list[float]]) -> None:
    iou, giou = box_iou(a, b), box_giou(a, b)
    assert np.all((iou >= 0.0) & (iou <= 1.0))
    assert np.all((giou >= -1.0) & (giou <= 1.0))
    assert np.all(giou <= iou)
    np.testing.assert_array_equal(iou, box_iou(b, a).T)
    np.testing.assert_array_equal(giou, box_giou(b, a).T)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(_boxes)
def test_iou_with_itself_is_one(a: list[list[float]]) -> None:
    arr = np.asarray(a)
    positive = (arr[:, 2] > arr[:, 0]) & (arr[:, 3] > arr[:, 1])
    d = np.diagonal(box_iou(arr, arr))
    g = np.diagonal(box_giou(arr, arr))
    assert np.all(d[positive] == 1.0)
    assert np.all(g[positive] == 1.0)
    assert np.all(d[~positive] == 0.0)  # documented value for zero-area boxes


def test_nested_boxes_giou_never_exceeds_iou() -> None:
    """Regression: union = (A + B) - inter can round above the enclosing area."""
    rng = np.random.default_rng(3)
    outer = _random_boxes(rng, 500, scale=1e4)
    t = rng.uniform(0, 1, size=(500, 4)) * 0.5
    w = outer[:, 2:] - outer[:, :2]
    inner = np.hstack([outer[:, :2] + t[:, :2] * w, outer[:, 2:] - t[:, 2:] * w])
    iou = np.diagonal(box_iou(outer, inner))
    giou = np.diagonal(box_giou(outer, inner))
    assert np.all(giou <= iou)


@pytest.mark.parametrize("origin", [0.0, 1e3, 1e7])
def test_huge_coordinates(origin: float) -> None:
    """Input policy: translation does not change IoU beyond |x| * eps (here 1e7 * 2e-16)."""
    a = np.array([[0.0, 0.0, 10.0, 20.0]]) + origin
    b = a + np.array([1.0, 0.0, 1.0, 0.0])
    # 9 x 20 overlap, union 200 + 200 - 180 = 220
    np.testing.assert_allclose(box_iou(a, b), [[180 / 220]], rtol=1e-9)
    assert box_iou(a, a)[0, 0] == 1.0


def test_tiny_boxes() -> None:
    """Sub-pixel boxes (1e-6 px) near the origin keep full relative precision."""
    a = np.array([[0.0, 0.0, 2e-6, 2e-6]])
    b = np.array([[1e-6, 0.0, 3e-6, 2e-6]])
    np.testing.assert_allclose(box_iou(a, b), [[1 / 3]], rtol=1e-9)
    # the disjoint-squares golden case scaled by 1e-6: GIoU -1/3
    np.testing.assert_allclose(
        box_giou([[0.0, 0, 1e-6, 1e-6]], [[2e-6, 0, 3e-6, 1e-6]]), [[-1 / 3]], rtol=1e-9
    )
    assert box_iou(a, a)[0, 0] == 1.0


def test_underflowing_area_counts_as_zero_area() -> None:
    """Outside the documented range results degrade gracefully: the area of a box with
    1e-176 px sides underflows to 0 and the box is treated as zero-area (IoU 0, no NaN)."""
    a = [[0.0, 0.0, 1e-176, 1e-176]]
    assert box_iou(a, a)[0, 0] == 0.0
    assert np.isfinite(box_giou(a, a)).all()


# ----------------------------------------------------------------------------- area, clip
def test_box_area_and_clip() -> None:
    assert box_area([[0.0, 0.0, 2.0, 3.0], [1.0, 1.0, 1.0, 5.0]]).tolist() == [6.0, 0.0]
    assert box_area(np.zeros((0, 4))).shape == (0,)
    out = clip_boxes([[-5.0, 2.0, 12.0, 8.0], [20.0, 20.0, 30.0, 30.0]], 10, 6)
    assert out.tolist() == [[0.0, 2.0, 10.0, 6.0], [10.0, 6.0, 10.0, 6.0]]
    assert clip_boxes(np.zeros((0, 4)), 10, 6).shape == (0, 4)
    with pytest.raises(UtrackError, match="width and height must be positive, got 0 and 6"):
        clip_boxes([[0.0, 0, 1, 1]], 0, 6)
    with pytest.raises(UtrackError, match="boxes must be xyxy"):
        box_area([[1.0, 0, 0, 1]])


# ----------------------------------------------------------------------------- conversions
def test_convert_golden() -> None:
    b = [[10.0, 20.0, 30.0, 60.0]]  # w = 20, h = 40
    assert convert_boxes(b, "xyxy", "xywh").tolist() == [[10.0, 20.0, 20.0, 40.0]]
    assert convert_boxes(b, "xyxy", "cxcywh").tolist() == [[20.0, 40.0, 20.0, 40.0]]
    assert convert_boxes(b, "xyxy", "cxcyah").tolist() == [[20.0, 40.0, 0.5, 40.0]]
    assert convert_boxes(b, "xyxy", "cxcysr").tolist() == [[20.0, 40.0, 800.0, 0.5]]


@pytest.mark.parametrize(("src", "dst"), PAIRS)
def test_convert_round_trip(src: str, dst: str) -> None:
    b = convert_boxes(MEANS, "xyxy", src)  # type: ignore[arg-type]
    out = convert_boxes(convert_boxes(b, src, dst), dst, src)  # type: ignore[arg-type]
    np.testing.assert_allclose(out, b, rtol=1e-13)
    assert convert_boxes(np.zeros((0, 4)), src, dst).shape == (0, 4)  # type: ignore[arg-type]
    # batch dimensions lead
    assert convert_boxes(np.stack([b, b]), src, dst).shape == (2, 2, 4)  # type: ignore[arg-type]


def test_convert_returns_new_array() -> None:
    b = np.array([[0.0, 0.0, 1.0, 1.0]])
    out = convert_boxes(b, "xyxy", "xyxy")
    out[0, 0] = 5.0
    assert b[0, 0] == 0.0


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (([[0, 0, 1, 1]], "tlwh", "xyxy"), r"src must be one of \['xyxy', .*\], got 'tlwh'"),
        (([[0, 0, 1, 1]], "xyxy", "xysr"), r"dst must be one of .* got 'xysr'"),
        (([[0, 0, 1]], "xyxy", "xywh"), r"boxes must have shape \(\.\.\., 4\), got \(1, 3\)"),
        (([[0, 0, np.inf, 1]], "xywh", "xyxy"), r"boxes contains NaN or inf"),
        (([[2, 0, 1, 1]], "xyxy", "xywh"), r"boxes must be xyxy with x1 <= x2"),
        (([[0, 0, -1, 1]], "xywh", "xyxy"), r"boxes has a negative width or height at \[0\]"),
        (([[0, 0, 1, -1]], "cxcywh", "xyxy"), r"negative width or height"),
        (([[0, 5, 4, 5]], "xyxy", "cxcyah"), r"must have positive height .* for format 'cxcyah'"),
        (([[0, 0, 1, 0]], "cxcyah", "xyxy"), r"must have a >= 0 and h > 0 for format 'cxcyah'"),
        (([[0, 0, 1, 0]], "cxcysr", "xyxy"), r"must have s >= 0 and r > 0 for format 'cxcysr'"),
        (([["a", 0, 1, 1]], "xywh", "xyxy"), r"boxes must be a real numeric array"),
    ],
)
def test_convert_errors(args: tuple[object, str, str], pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        convert_boxes(*args)  # type: ignore[arg-type]


@pytest.mark.parametrize(("src", "dst"), PAIRS)
def test_jacobian_matches_finite_differences(src: str, dst: str) -> None:
    b = convert_boxes(MEANS, "xyxy", src)  # type: ignore[arg-type]
    J = conversion_jacobian(b, src, dst)  # type: ignore[arg-type]
    assert J.shape == (2, 4, 4)
    num = np.zeros_like(J)
    for k in range(4):
        step = 1e-6 * max(1.0, float(np.abs(b[:, k]).max()))
        e = np.zeros(4)
        e[k] = step
        hi = convert_boxes(b + e, src, dst)  # type: ignore[arg-type]
        lo = convert_boxes(b - e, src, dst)  # type: ignore[arg-type]
        num[:, :, k] = (hi - lo) / (2 * step)
    np.testing.assert_allclose(J, num, rtol=1e-6, atol=1e-8)
    assert conversion_jacobian(np.zeros((0, 4)), src, dst).shape == (0, 4, 4)  # type: ignore[arg-type]


def test_jacobian_chain_rule() -> None:
    """d(c)/d(a) = d(c)/d(b) @ d(b)/d(a) at matching points."""
    for a, b, c in itertools.permutations(FORMATS, 3):
        pa = convert_boxes(MEANS, "xyxy", a)  # type: ignore[arg-type]
        pb = convert_boxes(pa, a, b)  # type: ignore[arg-type]
        lhs = conversion_jacobian(pa, a, c)  # type: ignore[arg-type]
        rhs = conversion_jacobian(pb, b, c) @ conversion_jacobian(pa, a, b)  # type: ignore[arg-type]
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-12)


def test_jacobian_errors() -> None:
    with pytest.raises(UtrackError, match="positive height to linearise an aspect-ratio format"):
        conversion_jacobian([[0.0, 0.0, 0.0, 1.0]], "cxcysr", "xyxy")
    with pytest.raises(UtrackError, match="must have positive height"):
        conversion_jacobian([[0.0, 0.0, 1.0, 0.0]], "xywh", "cxcyah")


def _mc_cov(samples: np.ndarray) -> np.ndarray:
    d = samples - samples.mean(axis=0)
    return d.T @ d / (len(samples) - 1)


@pytest.mark.parametrize("src", FORMATS)
def test_covariance_conversion_against_monte_carlo(src: str) -> None:
    """``J C J^T`` against the sample covariance of converted samples.

    The box is 60 x 120 px with corner stds of about 0.5 px, so second-order terms are
    about (0.5 / 60)^2 ~ 1e-4 of the first-order ones. With 200 000 samples the sampling
    error of a covariance entry is about sqrt(2 / 2e5) ~ 0.3 % of ``sigma_i sigma_j``;
    we allow 2 % of ``sigma_i sigma_j`` (correlation units).
    """
    rng = np.random.default_rng(11)
    a = rng.normal(size=(4, 4))
    c_xyxy = 0.25 * (a @ a.T / 4 + 0.2 * np.eye(4))  # corner stds ~ 0.5 px
    mean = MEANS[:1]
    mean_src = convert_boxes(mean, "xyxy", src)  # type: ignore[arg-type]
    c_src = convert_box_covariances(c_xyxy[None], mean, "xyxy", src)  # type: ignore[arg-type]
    samples = rng.multivariate_normal(mean_src[0], c_src[0], size=200_000, method="cholesky")
    for dst in FORMATS:
        pred = convert_box_covariances(c_src, mean_src, src, dst)[0]  # type: ignore[arg-type]
        emp = _mc_cov(convert_boxes(samples, src, dst))  # type: ignore[arg-type]
        sd = np.sqrt(np.diag(pred))
        np.testing.assert_allclose(emp / np.outer(sd, sd), pred / np.outer(sd, sd), atol=0.02)
        np.testing.assert_array_equal(pred, pred.T)


@pytest.mark.parametrize(("src", "dst"), list(itertools.product(LINEAR, LINEAR)))
def test_linear_covariance_conversion_is_exact(src: str, dst: str) -> None:
    """For linear formats ``J S J^T`` equals the sample covariance of the converted samples."""
    rng = np.random.default_rng(12)
    samples = rng.normal(size=(500, 4)) * 3.0 + convert_boxes(MEANS[:1], "xyxy", src)  # type: ignore[arg-type]
    emp_src = _mc_cov(samples)
    pred = convert_box_covariances(emp_src[None], samples[:1], src, dst)[0]  # type: ignore[arg-type]
    emp_dst = _mc_cov(convert_boxes(samples, src, dst))  # type: ignore[arg-type]
    np.testing.assert_allclose(pred, emp_dst, rtol=1e-9, atol=1e-9)


def test_covariance_conversion_golden_and_errors() -> None:
    # w = x2 - x1: var(w) = var(x1) + var(x2) = 2 for the identity
    c = convert_box_covariances(np.eye(4)[None], [[0.0, 0.0, 10.0, 10.0]], "xyxy", "xywh")
    np.testing.assert_array_equal(c[0, 2], [-1.0, 0.0, 2.0, 0.0])
    assert convert_box_covariances(
        np.zeros((0, 4, 4)), np.zeros((0, 4)), "xyxy", "cxcyah"
    ).shape == (0, 4, 4)
    with pytest.raises(
        UtrackError, match=r"covariances must have shape \(\.\.\., 4, 4\) matching boxes"
    ):
        convert_box_covariances(np.zeros((2, 4, 4)), np.zeros((1, 4)), "xyxy", "xywh")
    with pytest.raises(UtrackError, match="covariances contain NaN or inf"):
        convert_box_covariances(np.full((1, 4, 4), np.nan), [[0.0, 0, 1, 1]], "xyxy", "xywh")

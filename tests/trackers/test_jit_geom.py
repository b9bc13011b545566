"""The numba geometry kernels (``trackers._jit_geom``) against their NumPy twins.

Every kernel must give its twin's result: booleans exactly, floats to 1e-12 (the overlaps,
masks and relaxed boxes keep the twin's arithmetic order and are checked bit for bit).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.boxes import _iou_trusted
from utrack_core.config import UncertaintyConfig
from utrack_core.trackers import _np_geom

numba = pytest.importorskip("numba", reason="numba (optional accelerator) is not installed")

from utrack_core.trackers._numba import _jit_geom  # noqa: E402

TOL = {"rtol": 1e-12, "atol": 1e-12}


def _boxes(rng, n, scale=100.0):
    xy = rng.uniform(0, 10 * scale, size=(n, 2))
    return np.column_stack([xy, xy + rng.uniform(0.2 * scale, scale, size=(n, 2))])


def _mixed_boxes(rng, n):
    """Boxes of many sizes (sub-pixel to 1000 px), some far apart, some nested."""
    scales = 10.0 ** rng.uniform(-1, 3, size=n)
    xy = rng.uniform(0, 300, size=(n, 2))
    return np.column_stack([xy, xy + scales[:, None] * rng.uniform(0.2, 1.0, size=(n, 2))])


def _covs(rng, n, kind):
    if kind == "zero":
        return np.zeros((n, 4, 4))
    if kind == "diag":
        c = np.zeros((n, 4, 4))
        c[:, range(4), range(4)] = rng.uniform(0.5, 200.0, size=(n, 4))
        return c
    if kind == "diag_zeros":  # diagonal with some exactly zero variances
        c = _covs(rng, n, "diag")
        c[:, range(4), range(4)] *= rng.random((n, 4)) < 0.6
        return c
    if kind == "blocks":  # correlated corners, uncorrelated x1y1 / x2y2 blocks
        c = np.zeros((n, 4, 4))
        for s in (slice(0, 2), slice(2, 4)):
            a = rng.normal(size=(n, 2, 2)) * 3.0
            c[:, s, s] = a @ a.transpose(0, 2, 1)
        return c
    if kind == "rank3":  # rank deficient: singular to rounding
        a = rng.normal(size=(n, 4, 3)) * 4.0
        c = a @ a.transpose(0, 2, 1)
        return 0.5 * (c + c.transpose(0, 2, 1))
    if kind == "rank2":
        a = rng.normal(size=(n, 4, 2)) * 4.0
        c = a @ a.transpose(0, 2, 1)
        return 0.5 * (c + c.transpose(0, 2, 1))
    if kind == "scaled":  # full, with variances from 1e-2 to 1e4 px^2
        a = rng.normal(size=(n, 4, 4)) * 10.0 ** rng.uniform(-1, 2, size=(n, 4, 1))
        c = a @ a.transpose(0, 2, 1)
        return 0.5 * (c + c.transpose(0, 2, 1))
    a = rng.normal(size=(n, 4, 4)) * 4.0
    c = a @ a.transpose(0, 2, 1)
    return 0.5 * (c + c.transpose(0, 2, 1))  # exactly symmetric, as Detections demands


COV_KINDS = ["zero", "diag", "diag_zeros", "blocks", "full", "scaled", "rank3", "rank2"]


def _edge_pairs(rng):
    """Two box sets with identical, touching, nested and degenerate (zero-area) boxes."""
    a, b = _mixed_boxes(rng, 40), _mixed_boxes(rng, 55)
    b[:3] = a[:3]  # identical
    b[3] = a[3] + [a[3, 2] - a[3, 0], 0, a[3, 2] - a[3, 0], 0]  # touching on the right
    b[4] = a[4] + [0, a[4, 3] - a[4, 1], 0, a[4, 3] - a[4, 1]]  # touching below
    b[5] = [a[5, 2], a[5, 3], a[5, 2] + 5, a[5, 3] + 5]  # touching at a corner
    b[6] = 0.5 * (a[6] + a[6, [2, 3, 0, 1]])  # nested (a point at the centre)
    b[6, 2:] += 1.0
    b[7, 2] = b[7, 0]  # zero width
    b[8, 3] = b[8, 1]  # zero height
    b[9, 2:] = b[9, :2]  # a point
    a[10, 2:] = a[10, :2]  # a point among the rows
    b[10] = a[10]  # the same point: union and enclosure 0
    return a, b


def _check_float(got, want, shape):
    assert got.dtype == np.float64 and got.shape == shape
    np.testing.assert_allclose(got, want, **TOL)


# --------------------------------------------------------------------------- overlaps
@pytest.mark.parametrize("offset", [0.0, 1.0])
def test_iou_dense_equals_the_twin(offset):
    rng = np.random.default_rng(20)
    for a, b in [(_boxes(rng, 50), _boxes(rng, 55)), _edge_pairs(rng),
                 (_mixed_boxes(rng, 120), _mixed_boxes(rng, 90))]:
        want = _iou_trusted(a, b, offset)
        got = _jit_geom.iou_dense(a, b, offset)
        _check_float(got, want, want.shape)
        np.testing.assert_array_equal(got, want)  # bit identical
    a, b = _edge_pairs(rng)
    got = _jit_geom.iou_dense(a, b, offset)
    assert got[0, 0] == got[1, 1] == 1.0
    if offset == 0.0:  # the masked branch of the twin (a zero union) is taken
        assert got[10, 10] == 0.0 and _iou_trusted(a, b, offset)[10, 10] == 0.0
        assert got[3, 3] == got[4, 4] == got[5, 5] == 0.0


@pytest.mark.parametrize("offset", [0.0, 1.0])
@pytest.mark.parametrize(("t", "d"), [(0, 5), (5, 0), (0, 0), (1, 1)])
def test_iou_dense_of_empty_and_single_inputs(offset, t, d):
    rng = np.random.default_rng(21)
    a, b = _boxes(rng, t), _boxes(rng, d)
    got = _jit_geom.iou_dense(a, b, offset)
    _check_float(got, _iou_trusted(a, b, offset), (t, d))


def test_iou_dense_accepts_strided_inputs():
    rng = np.random.default_rng(22)
    a, b = _boxes(rng, 30), _boxes(rng, 40)
    a_f, b_s = np.asfortranarray(a), np.column_stack([b, b])[:, :4]
    np.testing.assert_array_equal(_jit_geom.iou_dense(a_f, b_s, 1.0),
                                  _iou_trusted(a, b, 1.0))


def test_giou_dense_equals_the_twin_on_both_branches():
    rng = np.random.default_rng(23)
    a, b = _boxes(rng, 50), _boxes(rng, 55)
    want = _np_geom.giou_dense(a, b)  # fast branch: every union and enclosure positive
    got = _jit_geom.giou_dense(a, b)
    _check_float(got, want, (50, 55))
    np.testing.assert_array_equal(got, want)
    a, b = _edge_pairs(rng)  # masked branch: a zero union and a zero enclosure
    want = _np_geom.giou_dense(a, b)
    got = _jit_geom.giou_dense(a, b)
    _check_float(got, want, (40, 55))
    np.testing.assert_array_equal(got, want)
    assert got[10, 10] == 0.0 and got[0, 0] == 1.0
    # Both branches of the twin agree with the kernel cell by cell.
    for i, j in itertools.product(range(12), range(12)):
        one = _np_geom.giou_dense(a[i:i + 1], b[j:j + 1])
        np.testing.assert_array_equal(got[i:i + 1, j:j + 1], one)
    a, b = _mixed_boxes(rng, 70), _mixed_boxes(rng, 60)
    np.testing.assert_array_equal(_jit_geom.giou_dense(a, b), _np_geom.giou_dense(a, b))


@pytest.mark.parametrize(("t", "d"), [(0, 5), (5, 0), (0, 0), (1, 1)])
def test_giou_dense_of_empty_and_single_inputs(t, d):
    rng = np.random.default_rng(24)
    a, b = _boxes(rng, t), _boxes(rng, d)
    _check_float(_jit_geom.giou_dense(a, b), _np_geom.giou_dense(a, b), (t, d))


# --------------------------------------------------------------------------- ellipses
def _dets(rng, n, kind, scale=20.0):
    boxes = _boxes(rng, n, scale=scale) if n else np.zeros((0, 4))
    covs = None
    if kind is not None:  # extents from far below to far above the thresholds
        covs = _covs(rng, n, kind) * 10.0 ** rng.uniform(-3, 0.5, size=(n, 1, 1))
    return Detections(boxes=boxes, scores=np.full(n, 0.9), covariances=covs)


@pytest.mark.parametrize("kind", COV_KINDS)
@pytest.mark.parametrize("rule", ["paper", "released", "axis_aligned"])
@pytest.mark.parametrize("prob", [0.95, 0.5])
def test_ellipse_masks_equal_the_twin(kind, rule, prob):
    rng = np.random.default_rng(25)
    unc = UncertaintyConfig(ellipse_filter=True, tau1=0.6, tau2=0.3, ellipse_rule=rule,
                            ellipse_prob=prob)
    for n, scale in ((200, 20.0), (50, 3.0), (1, 20.0), (0, 20.0)):
        dets = _dets(rng, n, kind, scale)
        want = _np_geom.ellipse_masks(dets, unc)
        got = _jit_geom.ellipse_masks(dets, unc)
        for g, w in zip(got, want, strict=True):
            assert g is not None and w is not None
            assert g.dtype == np.bool_ and g.shape == (n,)
            np.testing.assert_array_equal(g, w)
        if n == 200:  # the thresholds matter: both outcomes occur
            assert 0 < got[0].sum() < n or kind == "zero"


def test_ellipse_masks_on_the_thresholds():
    # Extents exactly at tau * w: "<=" keeps them, "released" (strict, halved) drops them.
    boxes = np.array([[0.0, 0.0, 10.0, 10.0], [0.0, 0.0, 4.0, 4.0]])
    covs = np.zeros((2, 4, 4))
    r2 = _jit_geom._quantile(0.95)
    covs[:, range(4), range(4)] = np.array([[3.0], [1.0]]) ** 2 / r2
    dets = Detections(boxes=boxes, scores=np.ones(2), covariances=covs)
    for rule in ("paper", "released", "axis_aligned"):
        unc = UncertaintyConfig(ellipse_filter=True, tau1=0.3, tau2=0.25, ellipse_rule=rule)
        for g, w in zip(_jit_geom.ellipse_masks(dets, unc), _np_geom.ellipse_masks(dets, unc),
                        strict=True):
            np.testing.assert_array_equal(g, w)


def test_ellipse_masks_off_or_without_covariances():
    rng = np.random.default_rng(26)
    on = UncertaintyConfig(ellipse_filter=True)
    assert _jit_geom.ellipse_masks(_dets(rng, 10, "full"), UncertaintyConfig()) == (None, None)
    assert _jit_geom.ellipse_masks(_dets(rng, 10, None), on) == (None, None)


@pytest.mark.parametrize("kind", COV_KINDS)
def test_relaxed_equals_the_twin(kind):
    rng = np.random.default_rng(27)
    for n in (50, 1, 0):
        boxes, covs = _mixed_boxes(rng, n), _covs(rng, n, kind)
        for prob in (0.95, 0.9, 0.3):
            want = _np_geom.relaxed(boxes, covs, prob)
            got = _jit_geom.relaxed(boxes, covs, prob)
            _check_float(got, want, (n, 4))
            np.testing.assert_array_equal(got, want)
        got = _jit_geom.relaxed(boxes, None, 0.9)
        np.testing.assert_array_equal(got, boxes)
        assert got is not boxes and got.dtype == np.float64


# --------------------------------------------------------------------------- noise
@pytest.mark.parametrize(("fmt", "mode"), list(itertools.product(
    ["cxcyah", "cxcysr"], ["jacobian", "released"])))
@pytest.mark.parametrize("kind", COV_KINDS)
def test_det_noise_equals_the_twin(fmt, mode, kind):
    rng = np.random.default_rng(30)
    for n in (50, 1, 0):
        for boxes in (_boxes(rng, n), _mixed_boxes(rng, n)):
            covs = _covs(rng, n, kind)
            want = _np_geom.det_noise(boxes, covs, fmt, mode)
            got = _jit_geom.det_noise(boxes, covs, fmt, mode)
            assert got.dtype == np.float64 and got.shape == (n, 4, 4)
            np.testing.assert_array_equal(got, got.transpose(0, 2, 1))
            # Rounding of J C J^T is relative to |J| |C| |J|^T (entries may cancel).
            scale = _abs_jcj(boxes, covs, fmt) + np.abs(want)
            np.testing.assert_array_less(np.abs(got - want), 1e-12 * scale + 1e-300)
            np.testing.assert_allclose(got, want, **TOL)


@pytest.mark.parametrize(("fmt", "mode"), list(itertools.product(
    ["cxcyah", "cxcysr"], ["jacobian", "released"])))
def test_kernels_that_gather_rows_equal_the_gathered_calls(fmt, mode):
    """det_noise and relaxed of rows `idx` (in the kernel) are the kernels of the copies."""
    from utrack_core.ellipse import chi2_2dof_quantile

    rng = np.random.default_rng(31)
    for n in (50, 1):
        boxes, covs = _mixed_boxes(rng, n), _covs(rng, n, "full")
        for idx in (rng.permutation(n)[: max(n // 2, 1)], np.zeros(0, dtype=np.int64),
                    np.array([0, 0], dtype=np.int64)):
            idx = idx.astype(np.int64)
            want = _jit_geom.det_noise(boxes[idx], covs[idx], fmt, mode)
            got = _jit_geom._det_noise_nb(
                boxes, covs, idx, True, _jit_geom._FMT_CODES[fmt], _jit_geom._MODE_CODES[mode],
                _jit_geom.MEASUREMENT_NOISE_RTOL, _jit_geom._TINY,
                _jit_geom.RELEASED_ASPECT_VARIANCE)
            np.testing.assert_array_equal(got, want)
            q = chi2_2dof_quantile(0.9)
            np.testing.assert_array_equal(
                _jit_geom._relaxed_nb(boxes, covs, idx, True, q),
                _jit_geom.relaxed(boxes[idx], covs[idx], 0.9))


def _abs_jcj(boxes, covs, fmt):
    w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    J = np.zeros((len(boxes), 4, 4))
    J[:, 0, [0, 2]] = J[:, 1, [1, 3]] = 0.5
    a = np.abs(np.stack([1 / h, w / h**2, 1 / h, w / h**2], axis=1))
    if fmt == "cxcyah":
        J[:, 2], J[:, 3, [1, 3]] = a, 1.0
    else:
        J[:, 3], J[:, 2] = a, np.stack([h, w, h, w], axis=1)
    return J @ np.abs(covs) @ J.transpose(0, 2, 1)

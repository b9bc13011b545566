"""``Detections``: an immutable, validated struct of arrays (rule 9)."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import Detection, Detections, UtrackError, UtrackNumericalWarning
from utrack_core._validation import SYMMETRY_RTOL

BOXES = np.array([[0.0, 0.0, 10.0, 20.0], [5.0, 5.0, 15.0, 25.0], [1.0, 2.0, 3.0, 4.0]])
SCORES = np.array([0.9, 0.4, 0.7])


def _dets(**kw: object) -> Detections:
    args: dict[str, object] = {"boxes": BOXES, "scores": SCORES}
    args.update(kw)
    return Detections(**args)  # type: ignore[arg-type]


def _covs(n: int, seed: int = 0) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, 4, 4))
    c = a @ a.swapaxes(1, 2) + np.eye(4)
    return 0.5 * (c + c.swapaxes(1, 2))


# ----------------------------------------------------------------------------- construction
def test_defaults_and_dtypes() -> None:
    d = Detections(boxes=[[0, 0, 10, 20]], scores=[1])
    assert d.boxes.dtype == np.float64
    assert d.scores.dtype == np.float64
    assert d.labels.dtype == np.int64
    assert d.labels.tolist() == [0]
    assert d.covariances is None
    assert not d.has_covariances
    assert dict(d.extras) == {}
    assert len(d) == 1


def test_extras_none_is_empty() -> None:
    assert dict(_dets(extras=None).extras) == {}


def test_arrays_are_read_only() -> None:
    d = _dets(covariances=_covs(3), extras={"emb": np.zeros((3, 2))})
    for arr in (d.boxes, d.scores, d.labels, d.covariances, d.extras["emb"]):
        assert arr is not None
        assert not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1
    with pytest.raises(AttributeError):
        d.boxes = BOXES  # type: ignore[misc]
    with pytest.raises(TypeError):
        d.extras["new"] = np.zeros(3)  # type: ignore[index]


def test_copies_on_construction() -> None:
    boxes, scores, labels = BOXES.copy(), SCORES.copy(), np.array([1, 2, 3])
    covs, emb = _covs(3), np.zeros((3, 2))
    d = Detections(boxes=boxes, scores=scores, labels=labels, covariances=covs, extras={"e": emb})
    boxes[0, 0] = scores[0] = labels[0] = covs[0, 0, 0] = emb[0, 0] = -7.0
    assert d.boxes[0, 0] == 0.0
    assert d.scores[0] == 0.9
    assert d.labels[0] == 1
    assert d.covariances is not None
    assert d.covariances[0, 0, 0] != -7.0
    assert d.extras["e"][0, 0] == 0.0
    # the caller's arrays are not frozen as a side effect
    assert boxes.flags.writeable and covs.flags.writeable


def test_variances_become_diagonal() -> None:
    var = np.array([[1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.0, 0.0]])
    d = _dets(covariances=var)
    assert d.covariances is not None
    assert d.covariances.shape == (3, 4, 4)
    np.testing.assert_array_equal(d.covariances[0], np.diag(var[0]))
    np.testing.assert_array_equal(d.covariances[2], np.zeros((4, 4)))


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"boxes": [[0, 0, 1]]}, r"boxes must have shape \(N, 4\), got \(1, 3\)"),
        ({"boxes": [[0, 0, np.nan, 1]] * 3}, r"boxes contains NaN or inf \(row 0"),
        ({"boxes": [[0, 0, 1, 1], [0, 0, 1, 1], [2, 0, 1, 1]]}, r"x1 <= x2 and y1 <= y2 \(row 2"),
        ({"scores": [0.5, 0.5]}, r"scores must have shape \(3,\), got \(2,\)"),
        ({"scores": [0.5, 0.5, 1.01]}, r"scores must lie in \[0, 1\] \(row 2: 1.01\)"),
        ({"labels": [1, 2, 2.5]}, r"labels must be integers \(row 2: 2.5\)"),
        ({"labels": [1, 2]}, r"labels must have shape \(3,\), got \(2,\)"),
        (
            {"covariances": np.zeros((2, 4, 4))},
            r"covariances must have shape \(3, 4, 4\) or \(3, 4\)",
        ),
        (
            {"extras": {"emb": np.zeros((2, 8))}},
            r"extra field 'emb' must have a leading dimension 3",
        ),
        ({"extras": {1: np.zeros(3)}}, r"extras keys must be str, got 1"),
    ],
)
def test_constructor_errors(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        _dets(**kwargs)


def test_constructor_covariance_errors_and_repairs() -> None:
    c = _covs(3)
    bad = c.copy()
    bad[1, 0, 3] += 1e-3 * np.abs(c[1]).max()
    with pytest.raises(UtrackError, match=r"covariances must be symmetric \(row 1"):
        _dets(covariances=bad)
    near = c.copy()
    near[2, 0, 3] += 0.5 * SYMMETRY_RTOL * np.abs(c[2]).max()
    with pytest.warns(UtrackNumericalWarning, match="symmetrised"):
        d = _dets(covariances=near)
    assert d.covariances is not None
    np.testing.assert_array_equal(d.covariances, d.covariances.swapaxes(1, 2))


def test_zero_area_and_extreme_coordinates_are_accepted() -> None:
    """Input policy: degenerate boxes and coordinates from 1e-6 to 1e7 px are valid."""
    boxes = np.array(
        [[5.0, 5.0, 5.0, 9.0], [1e7, 1e7, 1e7 + 10.0, 1e7 + 20.0], [0.0, 0.0, 1e-6, 2e-6]]
    )
    d = Detections(boxes=boxes, scores=[0.5, 0.5, 0.5], covariances=np.full((3, 4), 1e-12))
    np.testing.assert_array_equal(d.boxes, boxes)


# ----------------------------------------------------------------------------- from_array
def test_from_array_5_and_6_columns() -> None:
    a5 = np.column_stack([BOXES, SCORES])
    d5 = Detections.from_array(a5)
    np.testing.assert_array_equal(d5.boxes, BOXES)
    np.testing.assert_array_equal(d5.scores, SCORES)
    assert d5.labels.tolist() == [0, 0, 0]
    d6 = Detections.from_array(np.column_stack([a5, [3, 1, 2]]))
    assert d6.labels.tolist() == [3, 1, 2]
    np.testing.assert_array_equal(d6.to_array(), np.column_stack([a5, [3, 1, 2]]))


def test_from_array_xywh_and_cxcywh() -> None:
    # xywh [10, 20, 30, 40] -> xyxy [10, 20, 40, 60]; cxcywh [25, 40, 30, 40] -> the same
    d = Detections.from_array([[10, 20, 30, 40, 0.5]], box_format="xywh")
    assert d.boxes.tolist() == [[10.0, 20.0, 40.0, 60.0]]
    d = Detections.from_array([[25, 40, 30, 40, 0.5]], box_format="cxcywh")
    assert d.boxes.tolist() == [[10.0, 20.0, 40.0, 60.0]]


def test_from_array_covariances_are_xyxy_and_validated() -> None:
    c = _covs(1)
    d = Detections.from_array([[10, 20, 30, 40, 0.5]], box_format="xywh", covariances=c)
    assert d.covariances is not None
    np.testing.assert_array_equal(d.covariances, c)
    with pytest.raises(UtrackError, match=r"covariances must have shape \(1, 4, 4\)"):
        Detections.from_array([[10, 20, 30, 40, 0.5]], covariances=np.zeros((2, 4, 4)))


@pytest.mark.parametrize("shape", [(0, 5), (0, 6), (0, 0)])
def test_from_array_empty(shape: tuple[int, int]) -> None:
    d = Detections.from_array(np.zeros(shape))
    assert len(d) == 0
    assert d.boxes.shape == (0, 4)
    assert d.covariances is None
    d = Detections.from_array(np.zeros(shape), covariances=np.zeros((0, 4, 4)))
    assert d.covariances is not None
    assert d.covariances.shape == (0, 4, 4)
    with pytest.raises(UtrackError, match=r"covariances must have shape \(0, 4, 4\)"):
        Detections.from_array(np.zeros(shape), covariances=np.zeros((2, 4, 4)))


def test_from_array_errors() -> None:
    with pytest.raises(
        UtrackError, match=r"array must have shape \(N, 5\) or \(N, 6\), got \(2, 4\)"
    ):
        Detections.from_array(np.zeros((2, 4)))
    with pytest.raises(
        UtrackError, match=r"box_format must be 'xyxy', 'xywh' or 'cxcywh', got 'tlwh'"
    ):
        Detections.from_array(np.zeros((1, 5)), box_format="tlwh")
    with pytest.raises(UtrackError, match="array contains NaN or inf box coordinates"):
        Detections.from_array([[np.nan, 0, 1, 1, 0.5]], box_format="xywh")
    with pytest.raises(UtrackError, match=r"negative width or height"):
        Detections.from_array([[0, 0, -1, 1, 0.5]], box_format="xywh")
    with pytest.raises(UtrackError, match=r"scores must lie in \[0, 1\]"):
        Detections.from_array([[0, 0, 1, 1, 2.0]])
    with pytest.raises(UtrackError, match=r"array must be a rectangular numeric array"):
        Detections.from_array([[0, 0, 1, 1, 0.5], [0, 0, 1]])


# ----------------------------------------------------------------------------- empty, concat
def test_empty() -> None:
    e = Detections.empty()
    assert (e.boxes.shape, e.scores.shape, e.labels.shape) == ((0, 4), (0,), (0,))
    assert e.labels.dtype == np.int64
    assert e.covariances is None
    c = Detections.empty(with_covariances=True).covariances
    assert c is not None
    assert c.shape == (0, 4, 4)
    assert len(e[:]) == 0
    assert len(e[np.zeros(0, dtype=bool)]) == 0
    assert len(e[[]]) == 0
    assert list(e) == []


def test_concatenate() -> None:
    a = _dets(covariances=_covs(3), extras={"emb": np.ones((3, 2)), "only_a": np.ones(3)})
    b = Detections(
        boxes=[[0, 0, 1, 1]],
        scores=[0.2],
        labels=[5],
        covariances=_covs(1, 1),
        extras={"emb": np.zeros((1, 2))},
    )
    c = Detections.concatenate([a, b])
    assert len(c) == 4
    np.testing.assert_array_equal(c.boxes, np.vstack([a.boxes, b.boxes]))
    assert c.labels.tolist() == [0, 0, 0, 5]
    assert c.covariances is not None
    assert c.covariances.shape == (4, 4, 4)
    assert sorted(c.extras) == ["emb"]  # only the extras every part has
    assert c.extras["emb"].shape == (4, 2)
    assert not c.boxes.flags.writeable
    # covariances are dropped unless every part has them
    assert Detections.concatenate([a, _dets()]).covariances is None
    assert len(Detections.concatenate([])) == 0
    assert len(Detections.concatenate([Detections.empty(), Detections.empty()])) == 0
    assert Detections.concatenate(iter([a])).equals(a)


def test_concatenate_with_an_empty_part_keeps_covariances_and_extras() -> None:
    # one camera with nothing this frame must not cost the others their covariances
    a = _dets(covariances=_covs(3), extras={"emb": np.ones((3, 2))})
    for parts in ([Detections.empty(), a], [a, Detections.empty()], [a, Detections.empty(), a]):
        c = Detections.concatenate(parts)
        assert len(c) == 3 * sum(p is a for p in parts)
        assert c.covariances is not None and c.covariances.shape == (len(c), 4, 4)
        assert sorted(c.extras) == ["emb"]
    both_empty = Detections.concatenate([Detections.empty(with_covariances=True)] * 2)
    assert len(both_empty) == 0 and both_empty.covariances is not None
    assert Detections.concatenate([Detections.empty(), Detections.empty()]).covariances is None


def test_concatenate_errors() -> None:
    with pytest.raises(UtrackError, match=r"parts\[1\] is ndarray, not Detections"):
        Detections.concatenate([_dets(), np.zeros((1, 5))])  # type: ignore[list-item]
    a = _dets(extras={"emb": np.ones((3, 2))})
    b = _dets(extras={"emb": np.ones((3, 5))})
    with pytest.raises(UtrackError, match=r"extra field 'emb' cannot be concatenated"):
        Detections.concatenate([a, b])


# ----------------------------------------------------------------------------- indexing
def test_int_index_gives_row_view() -> None:
    d = _dets(labels=[4, 5, 6], covariances=_covs(3))
    row = d[1]
    assert isinstance(row, Detection)
    assert row.box.tolist() == BOXES[1].tolist()
    assert (row.score, row.label) == (0.4, 5)
    assert isinstance(row.score, float) and isinstance(row.label, int)
    assert row.covariance is not None
    assert row.covariance.shape == (4, 4)
    assert d[-1].label == 6
    assert d[np.int64(0)].label == 4
    assert _dets()[0].covariance is None
    with pytest.raises(IndexError, match="detection index 3 out of range for 3 detections"):
        d[3]
    with pytest.raises(IndexError, match="detection index -4 out of range"):
        d[-4]


def test_slices_masks_and_int_arrays() -> None:
    d = _dets(labels=[4, 5, 6], covariances=_covs(3), extras={"e": np.arange(3)})
    s = d[1:]
    assert isinstance(s, Detections)
    assert s.labels.tolist() == [5, 6]
    m = d[d.scores > 0.5]
    assert m.labels.tolist() == [4, 6]
    assert m.extras["e"].tolist() == [0, 2]
    r = d[np.array([2, 0, 0])]  # reorder and repeat
    assert r.labels.tolist() == [6, 4, 4]
    assert r.covariances is not None
    np.testing.assert_array_equal(r.covariances[0], d.covariances[2])  # type: ignore[index]
    assert d[[1]].labels.tolist() == [5]
    assert d[[True, False, True]].labels.tolist() == [4, 6]
    for sub in (s, m, r):
        assert not sub.boxes.flags.writeable
    assert len(d[np.array([], dtype=np.int64)]) == 0


def test_index_errors() -> None:
    d = _dets()
    with pytest.raises(IndexError, match=r"boolean mask must have shape \(3,\), got \(2,\)"):
        d[np.array([True, False])]
    with pytest.raises(
        IndexError, match="index must be int, slice, mask or int array, got float64"
    ):
        d[np.array([0.0, 1.0])]
    with pytest.raises(IndexError, match=r"integer index arrays must be 1-D, got shape \(1, 2\)"):
        d[np.array([[0, 1]])]
    with pytest.raises(IndexError, match="a bare bool is not a row index"):
        d[True]


def test_iteration_repr_equals() -> None:
    d = _dets(covariances=_covs(3), extras={"e": np.arange(3)})
    rows = list(d)
    assert len(rows) == 3 and all(isinstance(r, Detection) for r in rows)
    assert repr(d) == "Detections(n=3, with covariances, extras=['e'])"
    assert repr(_dets()) == "Detections(n=3, without covariances)"
    assert d.equals(d[:])
    assert not d.equals(d[:2])
    assert not d.equals(d.with_covariances(None))
    assert not d.equals(object())  # type: ignore[arg-type]
    assert not _dets().equals(_dets(labels=[0, 0, 1]))


# ----------------------------------------------------------------------------- covariances
def test_with_covariances() -> None:
    d = _dets(extras={"e": np.arange(3)})
    c = _covs(3)
    dc = d.with_covariances(c)
    assert dc.covariances is not None
    np.testing.assert_array_equal(dc.covariances, c)
    c[0, 0, 0] = -1.0  # copied
    assert dc.covariances[0, 0, 0] != -1.0
    assert not dc.covariances.flags.writeable
    assert dc.extras["e"].tolist() == [0, 1, 2]
    assert d.covariances is None  # the original is unchanged
    dv = d.with_covariances([[1.0, 2.0, 3.0, 4.0]] * 3)
    assert dv.covariances is not None
    np.testing.assert_array_equal(dv.covariances[1], np.diag([1.0, 2.0, 3.0, 4.0]))
    assert dc.with_covariances(None).covariances is None
    with pytest.raises(UtrackError, match=r"covariances must have shape \(3, 4, 4\) or \(3, 4\)"):
        d.with_covariances(np.zeros((2, 4)))


@pytest.mark.parametrize("with_cov", [False, True])
def test_detections_copy_and_pickle(with_cov):
    # a detector process handing frames to a tracker process pickles them
    import copy
    import pickle

    covs = np.tile(np.diag([4.0, 9.0, 4.0, 9.0]), (2, 1, 1)) if with_cov else None
    d = Detections(boxes=[[0.0, 0, 10, 20], [5, 5, 9, 9]], scores=[0.9, 0.4], labels=[0, 2],
                   covariances=covs, extras={"track_hint": np.array([7, 8])})
    for twin in (pickle.loads(pickle.dumps(d)), copy.deepcopy(d), copy.copy(d)):
        assert type(twin) is Detections and twin.equals(d)
        assert (twin.covariances is None) == (not with_cov)
        assert sorted(twin.extras) == ["track_hint"]
        assert not twin.boxes.flags.writeable and not twin.extras["track_hint"].flags.writeable
    empty = pickle.loads(pickle.dumps(Detections.empty()))
    assert len(empty) == 0 and not empty.extras


def test_detections_pickle_keeps_covariances_bit_for_bit(tmp_path):
    # The native reader keeps covariances as written (a tiny negative eigenvalue within
    # tolerance); a pickle must not repair them on the way.
    import pickle
    import warnings

    from utrack_core.io import read_detections, write_detections

    cov = np.diag([4.0, 4.0, 4.0, 4.0])
    cov[0, 2] = cov[2, 0] = 4.000000004  # smallest eigenvalue about -4e-9
    path = tmp_path / "d.txt"
    write_detections(path, [(1, Detections.trusted(np.array([[0.0, 0, 10, 20]]),
                                                   np.array([0.9]), covariances=cov[None]))])
    [(_, d)] = list(read_detections(path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        twin = pickle.loads(pickle.dumps(d))
    assert twin.equals(d) and np.array_equal(twin.covariances, d.covariances)

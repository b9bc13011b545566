"""The boundary validators of ``utrack_core._validation`` and the input policy they implement.

Every error message is matched (rule 20); every repair warns with ``UtrackNumericalWarning``
(pytest runs with ``filterwarnings = error``, so a silent path that warned would fail).
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import UtrackError, UtrackNumericalWarning
from utrack_core._validation import (
    PSD_RTOL,
    SILENT_PSD_RTOL,
    SILENT_SYMMETRY_RTOL,
    SYMMETRY_RTOL,
    as_boxes,
    as_covariances,
    as_labels,
    as_scores,
    check_array_field,
)


def _spd(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    a = rng.normal(size=(n, 4, 4))
    c = a @ a.swapaxes(1, 2) + 0.1 * np.eye(4)
    return scale * 0.5 * (c + c.swapaxes(1, 2))


def _with_eigenvalues(rng: np.random.Generator, evals: list[float]) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    c = (q * np.asarray(evals)) @ q.T
    return 0.5 * (c + c.T)


# ----------------------------------------------------------------------------- errors
def test_ustrack_error_is_value_error() -> None:
    assert issubclass(UtrackError, ValueError)
    assert issubclass(UtrackNumericalWarning, RuntimeWarning)


@pytest.mark.parametrize("bad", [np.zeros((3, 5)), np.zeros(4), np.zeros((2, 2, 4))])
def test_as_boxes_shape(bad: np.ndarray) -> None:
    with pytest.raises(UtrackError, match=r"boxes must have shape \(N, 4\), got"):
        as_boxes(bad)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_as_boxes_non_finite_names_row(value: float) -> None:
    b = np.array([[0.0, 0.0, 1.0, 1.0], [0.0, value, 1.0, 1.0]])
    with pytest.raises(UtrackError, match=r"boxes contains NaN or inf \(row 1"):
        as_boxes(b)


def test_as_boxes_order_names_row_and_hint() -> None:
    b = np.array([[0.0, 0.0, 1.0, 1.0], [5.0, 0.0, 4.0, 1.0]])
    with pytest.raises(UtrackError, match=r"x1 <= x2 and y1 <= y2 \(row 1.*convert_boxes"):
        as_boxes(b)
    with pytest.raises(UtrackError, match=r"det_boxes must be xyxy"):
        as_boxes([[0.0, 3.0, 1.0, 2.0]], "det_boxes")


@pytest.mark.parametrize(
    ("value", "pattern"),
    [
        ([["a", "b", "c", "d"]], r"must be a real numeric array, got dtype <U1"),
        (np.ones((1, 4), dtype=complex), r"must be a real numeric array, got dtype complex128"),
        ([[0, 0, 1, 1], [0, 0, 1]], r"must be a rectangular numeric array"),
    ],
)
def test_as_boxes_dtype(value: object, pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        as_boxes(value)  # type: ignore[arg-type]


def test_as_boxes_accepts_ints_and_empty() -> None:
    out = as_boxes([[0, 0, 2, 3]])
    assert out.dtype == np.float64
    assert as_boxes(np.zeros((0, 4))).shape == (0, 4)
    # zero-area boxes are valid input (their IoU is documented as 0)
    as_boxes([[1.0, 1.0, 1.0, 1.0]])


def test_as_scores_errors() -> None:
    with pytest.raises(UtrackError, match=r"scores must have shape \(2,\), got \(3,\)"):
        as_scores([0.1, 0.2, 0.3], 2)
    with pytest.raises(UtrackError, match=r"scores must lie in \[0, 1\] \(row 1: 1.5\)"):
        as_scores([0.5, 1.5], 2)
    with pytest.raises(UtrackError, match=r"must lie in \[0, 1\] \(row 0: -0.1\)"):
        as_scores([-0.1], 1)
    with pytest.raises(UtrackError, match=r"must lie in \[0, 1\] \(row 0: nan\)"):
        as_scores([np.nan], 1)
    assert as_scores([0.0, 1.0], 2).tolist() == [0.0, 1.0]  # closed interval


def test_as_labels() -> None:
    assert as_labels(None, 3).tolist() == [0, 0, 0]
    assert as_labels(None, 3).dtype == np.int64
    assert as_labels([1.0, 2.0], 2).tolist() == [1, 2]  # integral floats (MOT files)
    assert as_labels(np.array([True, False]), 2).tolist() == [1, 0]
    with pytest.raises(UtrackError, match=r"labels must be integers \(row 1: 2.5\)"):
        as_labels([1.0, 2.5], 2)
    with pytest.raises(UtrackError, match=r"labels must be integers \(row 0: nan\)"):
        as_labels([np.nan], 1)
    with pytest.raises(UtrackError, match=r"labels must have shape \(2,\), got \(3,\)"):
        as_labels([1, 2, 3], 2)
    with pytest.raises(UtrackError, match=r"labels must be a real numeric array"):
        as_labels(["cat"], 1)


# ----------------------------------------------------------------------------- covariances
def test_as_covariances_shapes() -> None:
    with pytest.raises(
        UtrackError, match=r"must have shape \(2, 4, 4\) or \(2, 4\), got \(2, 3, 3\)"
    ):
        as_covariances(np.zeros((2, 3, 3)), 2)
    with pytest.raises(
        UtrackError, match=r"must have shape \(1, 4, 4\) or \(1, 4\), got \(2, 4, 4\)"
    ):
        as_covariances(np.zeros((2, 4, 4)), 1)
    assert as_covariances(np.zeros((0, 4, 4)), 0).shape == (0, 4, 4)
    assert as_covariances(np.zeros((0, 4)), 0).shape == (0, 4, 4)


def test_as_covariances_variances_become_diagonal() -> None:
    out = as_covariances([[1.0, 2.0, 3.0, 4.0]], 1)
    np.testing.assert_array_equal(out[0], np.diag([1.0, 2.0, 3.0, 4.0]))
    with pytest.raises(UtrackError, match=r"\(variances\) must be >= 0 \(row 0"):
        as_covariances([[1.0, -2.0, 3.0, 4.0]], 1)
    with pytest.raises(UtrackError, match=r"\(variances\) contain NaN or inf \(row 0\)"):
        as_covariances([[1.0, np.nan, 3.0, 4.0]], 1)


def test_as_covariances_non_finite() -> None:
    c = np.stack([np.eye(4), np.eye(4)])
    c[1, 2, 2] = np.inf
    with pytest.raises(UtrackError, match=r"covariances contain NaN or inf \(row 1\)"):
        as_covariances(c, 2)


def test_as_covariances_exact_input_unchanged_and_silent() -> None:
    rng = np.random.default_rng(0)
    c = _spd(rng, 5)
    out = as_covariances(c, 5)
    np.testing.assert_array_equal(out, c)


def test_as_covariances_roundoff_asymmetry_is_silent() -> None:
    c = _spd(np.random.default_rng(1), 1)
    c[0, 0, 1] *= 1.0 + 0.1 * SILENT_SYMMETRY_RTOL
    out = as_covariances(c, 1)  # no warning (filterwarnings = error would raise)
    np.testing.assert_array_equal(out, out.swapaxes(1, 2))


def test_as_covariances_symmetrises_within_tolerance_with_warning() -> None:
    c = _spd(np.random.default_rng(2), 2)
    scale = np.abs(c[1]).max()
    c[1, 0, 1] += 0.5 * SYMMETRY_RTOL * scale
    with pytest.warns(UtrackNumericalWarning, match=r"1 covariance\(s\) symmetrised"):
        out = as_covariances(c, 2)
    np.testing.assert_array_equal(out, out.swapaxes(1, 2))
    np.testing.assert_allclose(out[1, 0, 1], c[1, 0, 1] - 0.25 * SYMMETRY_RTOL * scale)


def test_as_covariances_rejects_asymmetry_beyond_tolerance() -> None:
    c = _spd(np.random.default_rng(3), 2)
    c[1, 0, 1] += 2 * SYMMETRY_RTOL * np.abs(c[1]).max()
    with pytest.raises(
        UtrackError, match=r"must be symmetric \(row 1: relative asymmetry .* > tolerance 1e-06\)"
    ):
        as_covariances(c, 2)


def test_as_covariances_rejects_negative_variance() -> None:
    c = np.eye(4)[None].copy()
    c[0, 3, 3] = -1e-3
    with pytest.raises(
        UtrackError, match=r"positive semi-definite \(row 0 has a negative variance"
    ):
        as_covariances(c, 1)


def test_as_covariances_rejects_indefinite() -> None:
    c = _with_eigenvalues(np.random.default_rng(4), [-1e-3, 1.0, 2.0, 3.0])[None]
    with pytest.raises(
        UtrackError, match=r"positive semi-definite \(row 0: smallest eigenvalue -0.001"
    ):
        as_covariances(c, 1)


def test_as_covariances_clips_small_negative_eigenvalue_with_warning() -> None:
    rng = np.random.default_rng(5)
    c = np.stack([_with_eigenvalues(rng, [-0.1 * PSD_RTOL * 3.0, 1.0, 2.0, 3.0]), np.eye(4)])
    with pytest.warns(
        UtrackNumericalWarning, match=r"clipped tiny negative eigenvalues of 1 covariance"
    ):
        out = as_covariances(c, 2)
    assert np.linalg.eigvalsh(out[0]).min() >= -SILENT_PSD_RTOL * 3.0
    np.testing.assert_allclose(out[0], c[0], atol=1e-8)
    np.testing.assert_array_equal(out[1], np.eye(4))  # untouched row
    np.testing.assert_array_equal(out, out.swapaxes(1, 2))


def test_as_covariances_accepts_roundoff_singular_silently() -> None:
    """Exactly PSD but singular covariances (rank 3 of A A^T) pass unchanged, silently.

    ``eigvalsh`` reports a smallest eigenvalue of about -1e-16 * lambda_max for about half
    of them; before SILENT_PSD_RTOL existed, each triggered a warning.
    """
    rng = np.random.default_rng(6)
    a = rng.normal(size=(200, 4, 3)) * rng.uniform(0.1, 50.0, size=(200, 1, 1))
    c = a @ a.swapaxes(1, 2)
    c = 0.5 * (c + c.swapaxes(1, 2))
    assert (np.linalg.eigvalsh(c)[:, 0] < 0).any()  # the case is really exercised
    out = as_covariances(c, 200)
    np.testing.assert_array_equal(out, c)


@pytest.mark.parametrize("scale", [1e-12, 1.0, 1e14])
def test_covariance_tolerances_are_relative(scale: float) -> None:
    """The policy is scale-free: stds from 1e-6 px to 1e7 px behave alike."""
    rng = np.random.default_rng(7)
    c = _spd(rng, 3, scale)
    np.testing.assert_array_equal(as_covariances(c, 3), c)
    bad = c.copy()
    bad[0, 1, 2] += 2 * SYMMETRY_RTOL * np.abs(c[0]).max()
    with pytest.raises(UtrackError, match="must be symmetric"):
        as_covariances(bad, 3)
    ok = c.copy()
    ok[0, 1, 2] += 0.5 * SYMMETRY_RTOL * np.abs(c[0]).max()
    with pytest.warns(UtrackNumericalWarning, match="symmetrised"):
        as_covariances(ok, 3)


def test_zero_covariance_is_valid() -> None:
    np.testing.assert_array_equal(as_covariances(np.zeros((1, 4, 4)), 1), np.zeros((1, 4, 4)))


def test_check_array_field() -> None:
    assert check_array_field(np.zeros((3, 2)), 3, "emb").shape == (3, 2)
    with pytest.raises(
        UtrackError, match=r"extra field 'emb' must have a leading dimension 3, got \(2, 2\)"
    ):
        check_array_field(np.zeros((2, 2)), 3, "emb")
    with pytest.raises(
        UtrackError, match=r"extra field 'x' must have a leading dimension 1, got \(\)"
    ):
        check_array_field(5, 1, "x")


# ----------------------------------------------------------------------------- fast paths
def test_the_fast_score_test_decides_as_the_detailed_one() -> None:
    # The fast path compares float bits as unsigned integers: check its edges.
    tiny = np.finfo(np.float64).smallest_subnormal
    ok = [0.0, -0.0, tiny, 0.5, np.nextafter(1.0, 0.0), 1.0]
    np.testing.assert_array_equal(as_scores(np.array(ok), len(ok)), ok)
    for bad, shown in ((np.nextafter(1.0, 2.0), "1.0000000000000002"), (-tiny, "-5e-324"),
                       (np.inf, "inf"), (-np.inf, "-inf"), (np.nan, "nan"),
                       (-np.nan, "nan")):
        with pytest.raises(UtrackError, match=rf"must lie in \[0, 1\] \(row 2: {shown}\)"):
            as_scores(np.array([0.2, 0.7, bad]), 3)


def test_the_fast_covariance_test_decides_as_the_full_checks() -> None:
    from utrack_core._validation import _plainly_valid, _repair_covariances

    rng = np.random.default_rng(12)
    tiny = np.finfo(np.float64).smallest_subnormal
    specials = [0.0, -0.0, tiny, 1e300, -tiny, np.inf, np.nan, -1.0]
    n_fast = 0
    for trial in range(400):
        n = int(rng.integers(1, 6))
        c = np.zeros((n, 4, 4))
        c[:, range(4), range(4)] = rng.uniform(0.0, 50.0, (n, 4))
        if trial % 2:
            c[rng.integers(n), rng.integers(4), rng.integers(4)] = rng.choice(specials)
        if trial % 5 == 0:
            c = c + 0.01 * _spd(rng, n)  # full, exactly symmetric
        if _plainly_valid(c):
            n_fast += 1
            # accepted by the fast test: the full checks accept it unchanged, silently
            np.testing.assert_array_equal(_repair_covariances(c.copy(), "covariances"), c)
    assert n_fast > 200
    # the edges: -0.0 on the diagonal goes to the full checks, which accept it
    c = np.eye(4)[None].copy()
    c[0, 2, 2] = -0.0
    assert not _plainly_valid(c)
    np.testing.assert_array_equal(as_covariances(c, 1), c)
    for bad, match in ((np.inf, r"contain NaN or inf \(row 0\)"),
                       (np.nan, r"contain NaN or inf \(row 0\)"),
                       (-tiny, r"positive semi-definite \(row 0 has a negative variance")):
        c[0, 2, 2] = bad
        with pytest.raises(UtrackError, match=match):
            as_covariances(c, 1)

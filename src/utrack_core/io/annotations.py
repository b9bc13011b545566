"""One frame of labelled boxes with track ids: ground truth or tracker results read from a file.

:class:`Annotations` is what the ground-truth and result readers return
(:func:`~utrack_core.io.read_mot_ground_truth`, :func:`~utrack_core.io.read_mot_results`,
:func:`~utrack_core.io.read_bdd100k`). It is a struct of arrays like
:class:`~utrack_core.Detections`, plus track ids, visibility and an ignore flag, and it
keeps the confidence column as the file has it (MOTChallenge results use ``-1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from .._validation import as_boxes, as_labels
from ..detections import Detections
from ..errors import UtrackError

__all__ = ["UNKNOWN", "Annotations"]

#: Value of ``labels`` and ``visibility`` where a file format has no such column
#: (MOTChallenge convention).
UNKNOWN = -1


def _freeze(arr: npt.NDArray[Any]) -> npt.NDArray[Any]:
    arr.setflags(write=False)
    return arr


def _finite(value: npt.ArrayLike | None, n: int, name: str, default: float) -> FloatArray:
    if value is None:
        return np.full(n, default)
    arr = np.asarray(value)
    if (
        arr.dtype == object
        or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_)
        or np.issubdtype(arr.dtype, np.complexfloating)
    ):
        raise UtrackError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    out = np.array(arr, dtype=np.float64)
    if out.shape != (n,):
        raise UtrackError(f"{name} must have shape ({n},), got {out.shape}")
    if not np.isfinite(out).all():
        row = int(np.flatnonzero(~np.isfinite(out))[0])
        raise UtrackError(f"{name} contains NaN or inf (row {row})")
    return out


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Annotations:
    """Labelled boxes of one frame, as arrays over K rows.

    Parameters
    ----------
    ids : array_like of int, shape (K,)
        Track ids, unique within the frame.
    boxes : array_like, shape (K, 4)
        xyxy boxes in pixels, ``x1 <= x2`` and ``y1 <= y2`` (converted from the file's
        format; MOTChallenge ``x, y, w, h`` become ``x, y, x + w, y + h``, with no
        1-based pixel shift).
    scores : array_like, shape (K,), optional
        Confidence column as in the file (finite, any range: MOTChallenge results write
        ``-1``, ground truth holds its 0/1 "consider" flag); default 1.
    labels : array_like of int, shape (K,), optional
        Class ids (MOTChallenge class column, or the BDD100K class map); ``-1`` where the
        format has none (the default).
    visibility : array_like, shape (K,), optional
        Visible fraction in [0, 1] (MOT16/17/20 ground truth); ``-1`` where unknown
        (the default).
    ignore : array_like of bool, shape (K,), optional
        True for rows that evaluators do not count as targets: MOTChallenge ground truth
        with confidence 0, BDD100K crowd boxes and distractor categories. Default False.

    Raises
    ------
    UtrackError
        When a field has the wrong shape or holds invalid values.

    Examples
    --------
    >>> gt = Annotations(ids=[3, 7], boxes=[[0, 0, 10, 20], [5, 5, 15, 25]])
    >>> len(gt), gt.labels.tolist(), gt.ignore.tolist()
    (2, [-1, -1], [False, False])
    """

    ids: IntArray
    boxes: FloatArray
    scores: FloatArray = None  # type: ignore[assignment]
    labels: IntArray = None  # type: ignore[assignment]
    visibility: FloatArray = None  # type: ignore[assignment]
    ignore: BoolArray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        boxes = np.array(as_boxes(self.boxes), copy=True)
        n = boxes.shape[0]
        ids = np.array(as_labels(self.ids, n, "ids"), copy=True)
        if len(np.unique(ids)) != n:
            values, counts = np.unique(ids, return_counts=True)
            raise UtrackError(
                f"ids must be unique within a frame; {int(values[counts > 1][0])} repeats"
            )
        scores = _finite(self.scores, n, "scores", 1.0)
        labels = (
            np.full(n, UNKNOWN, dtype=np.int64)
            if self.labels is None
            else np.array(as_labels(self.labels, n), copy=True)
        )
        visibility = _finite(self.visibility, n, "visibility", float(UNKNOWN))
        bad = ~(((visibility >= 0) & (visibility <= 1)) | (visibility == UNKNOWN))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise UtrackError(
                f"visibility must lie in [0, 1] or be {UNKNOWN} (row {row}: {visibility[row]!r})"
            )
        if self.ignore is None:
            ignore = np.zeros(n, dtype=np.bool_)
        else:
            ign = np.asarray(self.ignore)
            if ign.dtype != np.bool_ or ign.shape != (n,):
                raise UtrackError(
                    f"ignore must be a bool array of shape ({n},), got {ign.dtype} {ign.shape}"
                )
            ignore = ign.copy()
        for name, arr in (
            ("ids", ids),
            ("boxes", boxes),
            ("scores", scores),
            ("labels", labels),
            ("visibility", visibility),
            ("ignore", ignore),
        ):
            object.__setattr__(self, name, _freeze(arr))

    @classmethod
    def _trusted(
        cls,
        ids: IntArray,
        boxes: FloatArray,
        scores: FloatArray,
        labels: IntArray,
        visibility: FloatArray,
        ignore: BoolArray,
    ) -> Annotations:
        """Build without validation from arrays that already satisfy the invariants."""
        obj = object.__new__(cls)
        for name, arr in (
            ("ids", ids),
            ("boxes", boxes),
            ("scores", scores),
            ("labels", labels),
            ("visibility", visibility),
            ("ignore", ignore),
        ):
            object.__setattr__(obj, name, _freeze(arr))
        return obj

    @classmethod
    def empty(cls) -> Annotations:
        """Return a frame without boxes."""
        return cls._trusted(
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 4)),
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
            np.zeros(0),
            np.zeros(0, dtype=np.bool_),
        )

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def __getitem__(self, index: slice | npt.NDArray[Any]) -> Annotations:
        """Select rows with a slice, a boolean mask of length K or an integer index array."""
        if isinstance(index, (int, np.integer)):
            raise IndexError("index Annotations with a slice, a mask or an index array")
        if not isinstance(index, slice):
            idx = np.asarray(index)
            if idx.dtype == np.bool_ and idx.shape != (len(self),):
                raise IndexError(f"boolean mask must have shape ({len(self)},), got {idx.shape}")
            if idx.dtype != np.bool_:
                idx = idx.astype(np.int64)
            index = idx
        return Annotations._trusted(
            self.ids[index],
            self.boxes[index],
            self.scores[index],
            self.labels[index],
            self.visibility[index],
            self.ignore[index],
        )

    def __repr__(self) -> str:
        return f"Annotations(n={len(self)}, ids={self.ids.tolist()})"

    def to_detections(self) -> Detections:
        """Return the boxes as :class:`~utrack_core.Detections` (ids dropped).

        Returns
        -------
        Detections
            Boxes, scores and labels (unknown labels ``-1`` are kept); no covariances.

        Raises
        ------
        UtrackError
            When a score lies outside [0, 1] (e.g. the ``-1`` of MOTChallenge results).
        """
        return Detections(boxes=self.boxes, scores=self.scores, labels=self.labels)

    def equals(self, other: Annotations) -> bool:
        """Exact equality of every array."""
        if not isinstance(other, Annotations):
            return False
        return all(
            np.array_equal(getattr(self, name), getattr(other, name))
            for name in ("ids", "boxes", "scores", "labels", "visibility", "ignore")
        )


class TrackRows(Protocol):
    """What the result writers need of one frame (``Tracks`` or ``Annotations``)."""

    @property
    def ids(self) -> IntArray: ...
    @property
    def boxes(self) -> FloatArray: ...
    @property
    def scores(self) -> FloatArray: ...


class LabelledRows(TrackRows, Protocol):
    """:class:`TrackRows` with class ids (what the BDD100K writer needs)."""

    @property
    def labels(self) -> IntArray: ...

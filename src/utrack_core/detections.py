"""One frame of detections: an immutable struct of arrays.

``Detections`` is the format every part of the project exchanges: the trackers consume
it, the file readers produce it, and ``probyolox`` emits it. Arrays are validated and
copied on construction and made read-only, so a ``Detections`` can be shared freely.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple, cast

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray, IntArray
from ._validation import as_boxes, as_covariances, as_labels, as_scores, check_array_field
from .errors import UtrackError

__all__ = ["Detection", "Detections"]


class Detection(NamedTuple):
    """One row of :class:`Detections` (a convenience view; trackers use the arrays).

    Attributes
    ----------
    box : ndarray of float64, shape (4,)
        xyxy, pixels.
    score : float
        Confidence in [0, 1].
    label : int
        Class id.
    covariance : ndarray of float64, shape (4, 4), or None
        Box covariance over ``(x1, y1, x2, y2)``, pixels squared.
    """

    box: FloatArray
    score: float
    label: int
    covariance: FloatArray | None


_EMPTY_EXTRAS: Mapping[str, npt.NDArray[Any]] = MappingProxyType({})


def _freeze(arr: npt.NDArray[Any]) -> npt.NDArray[Any]:
    arr.setflags(write=False)
    return arr


def _owned(checked: npt.NDArray[Any], given: object) -> npt.NDArray[Any]:
    """Return `checked` if it is a new array, else a copy (never the caller's memory).

    The checks return their input when it already had the right dtype: copy it then, or
    when it views other memory (a slice, a buffer); conversions made a fresh array.
    """
    if checked is given or checked.base is not None:
        return checked.copy()
    return checked


@dataclass(frozen=True, slots=True, kw_only=True, eq=False, init=False)
class Detections:
    """Detections of one frame, as arrays over N rows.

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy in pixels (x right, y down), ``x1 <= x2`` and ``y1 <= y2``.
    scores : array_like, shape (N,)
        Confidences in [0, 1].
    labels : array_like of int, shape (N,), optional
        Class ids; default all 0.
    covariances : array_like, shape (N, 4, 4) or (N, 4), optional
        Box covariances over ``(x1, y1, x2, y2)`` in pixels squared (symmetric PSD), or
        per-coordinate variances taken as diagonal covariances. ``None`` when the detector
        gives no uncertainty; the uncertainty extensions then fall back to the baselines.
    extras : mapping of str to array_like, optional
        Extra per-row fields (e.g. ``{"embedding": (N, 128)}``), each with leading dim N.

    Raises
    ------
    UtrackError
        When a field has the wrong shape or holds invalid values (the message names the
        field and the first bad row). See ``docs/input_policy.md``.

    Examples
    --------
    >>> dets = Detections(boxes=[[0, 0, 10, 20], [5, 5, 15, 25]], scores=[0.9, 0.4])
    >>> len(dets), dets.boxes.dtype, dets.labels.tolist()
    (2, dtype('float64'), [0, 0])
    >>> len(dets[dets.scores > 0.5])
    1
    """

    boxes: FloatArray
    scores: FloatArray
    labels: IntArray
    covariances: FloatArray | None
    extras: Mapping[str, npt.NDArray[Any]]

    def __init__(
        self,
        *,
        boxes: npt.ArrayLike,
        scores: npt.ArrayLike,
        labels: npt.ArrayLike | None = None,
        covariances: npt.ArrayLike | None = None,
        extras: Mapping[str, npt.ArrayLike] | None = None,
    ) -> None:
        # Written out rather than generated: the per-frame cost of a frozen dataclass's
        # __init__ + __post_init__ is a measurable part of building 50 rows (docs/speed.md).
        # _owned and _freeze inlined (each array: a copy unless the check made a new one,
        # then read-only), for the same reason.
        box_arr = as_boxes(boxes)
        if box_arr is boxes or box_arr.base is not None:
            box_arr = box_arr.copy()
        n = box_arr.shape[0]
        score_arr = as_scores(scores, n)
        if score_arr is scores or score_arr.base is not None:
            score_arr = score_arr.copy()
        label_arr = as_labels(labels, n)
        if label_arr is labels or label_arr.base is not None:
            label_arr = label_arr.copy()
        covs = None
        if covariances is not None:
            covs = as_covariances(covariances, n)
            if covs is covariances or covs.base is not None:
                covs = covs.copy()
            covs.flags.writeable = False
        fields = {}
        if extras:
            for key, value in dict(extras).items():
                if not isinstance(key, str):
                    raise UtrackError(f"extras keys must be str, got {key!r}")
                fields[key] = _freeze(check_array_field(value, n, key).copy())
        box_arr.flags.writeable = False
        score_arr.flags.writeable = False
        label_arr.flags.writeable = False
        setattr_ = object.__setattr__
        setattr_(self, "boxes", box_arr)
        setattr_(self, "scores", score_arr)
        setattr_(self, "labels", label_arr)
        setattr_(self, "covariances", covs)
        setattr_(self, "extras", _EMPTY_EXTRAS if not fields else MappingProxyType(fields))

    # ------------------------------------------------------------------ construction
    @classmethod
    def trusted(
        cls,
        boxes: FloatArray,
        scores: FloatArray,
        labels: IntArray | None = None,
        covariances: FloatArray | None = None,
        extras: Mapping[str, npt.NDArray[Any]] | None = None,
    ) -> Detections:
        """Build without validation or copies, for producers that guarantee their arrays.

        For code that makes detections itself and can promise every invariant the
        constructor checks (the file readers of :mod:`utrack_core.io`, ``probyolox``):
        it costs a few microseconds whatever N is. The arrays are taken over, not
        copied, and made read-only; the caller must not keep writing to them.

        Parameters
        ----------
        boxes : ndarray of float64, shape (N, 4)
            Finite xyxy pixels with ``x1 <= x2`` and ``y1 <= y2``.
        scores : ndarray of float64, shape (N,)
            In [0, 1].
        labels : ndarray of int64, shape (N,), optional
            Class ids; default all 0.
        covariances : ndarray of float64, shape (N, 4, 4), optional
            Finite, exactly symmetric, positive semi-definite (smallest eigenvalue at
            least ``-SILENT_PSD_RTOL * lambda_max``), pixels squared.
        extras : mapping of str to ndarray, optional
            Per-row fields with leading dimension N.

        Returns
        -------
        Detections

        Notes
        -----
        Nothing is checked: input that breaks these rules gives wrong tracking results,
        not an error. Anything that comes from a user, a file written by others or a
        network goes through the constructor, which checks the same rules (about 12 us
        at N = 50 with diagonal covariances, docs/speed.md). The tests check each producer's
        output against the constructor's rules.
        """
        obj = object.__new__(cls)
        if labels is None:
            labels = np.zeros(len(boxes), dtype=np.int64)
        object.__setattr__(obj, "boxes", _freeze(boxes))
        object.__setattr__(obj, "scores", _freeze(scores))
        object.__setattr__(obj, "labels", _freeze(labels))
        object.__setattr__(
            obj, "covariances", None if covariances is None else _freeze(covariances)
        )
        object.__setattr__(
            obj,
            "extras",
            MappingProxyType({k: _freeze(v) for k, v in extras.items()})
            if extras
            else _EMPTY_EXTRAS,
        )
        return obj

    @classmethod
    def empty(cls, *, with_covariances: bool = False) -> Detections:
        """Return zero detections.

        Parameters
        ----------
        with_covariances : bool, keyword-only
            Give the result a (0, 4, 4) covariance array instead of None.

        Returns
        -------
        Detections
            Boxes (0, 4), scores (0,), labels (0,) int64.

        Examples
        --------
        >>> Detections.empty().boxes.shape, Detections.empty(with_covariances=True).has_covariances
        ((0, 4), True)
        """
        return cls.trusted(
            np.zeros((0, 4)),
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 4, 4)) if with_covariances else None,
            {},
        )

    @classmethod
    def from_array(
        cls,
        array: npt.ArrayLike,
        *,
        box_format: str = "xyxy",
        covariances: npt.ArrayLike | None = None,
    ) -> Detections:
        """Build from the ``(N, 5)`` / ``(N, 6)`` arrays trackers exchange.

        Parameters
        ----------
        array : array_like, shape (N, 5) or (N, 6)
            Columns ``[x1, y1, x2, y2, score]`` (ByteTrack, OC-SORT) or
            ``[x1, y1, x2, y2, score, class]`` (boxmot); the box columns are in
            `box_format`.
        box_format : {"xyxy", "xywh", "cxcywh"}
            Format of the first four columns.
        covariances : array_like, shape (N, 4, 4) or (N, 4), optional
            Box covariances, in **xyxy** pixels squared whatever `box_format` is.

        Returns
        -------
        Detections

        Raises
        ------
        UtrackError
            On a wrong shape, an unknown `box_format`, or any invalid field (see the
            class). An empty ``(0, 0)`` array is accepted as "no detections".

        Examples
        --------
        >>> Detections.from_array([[10, 20, 30, 40, 0.8, 2]]).labels.tolist()
        [2]
        >>> Detections.from_array([[10, 20, 20, 20, 0.8]], box_format="xywh").boxes.tolist()
        [[10.0, 20.0, 30.0, 40.0]]
        """
        from .boxes import convert_boxes

        if box_format not in ("xyxy", "xywh", "cxcywh"):
            raise UtrackError(
                f"box_format must be 'xyxy', 'xywh' or 'cxcywh', got {box_format!r}"
            )
        try:
            arr = np.asarray(array, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise UtrackError(f"array must be a rectangular numeric array: {exc}") from None
        if arr.ndim == 2 and arr.shape[0] == 0 and arr.shape[1] in (0, 5, 6):
            if covariances is None:
                return cls.empty()
            return cls(
                boxes=np.zeros((0, 4)),
                scores=np.zeros(0),
                covariances=cast("FloatArray | None", covariances),
            )
        if arr.ndim != 2 or arr.shape[1] not in (5, 6):
            raise UtrackError(f"array must have shape (N, 5) or (N, 6), got {arr.shape}")
        boxes = arr[:, :4]
        if box_format != "xyxy":
            if not np.isfinite(boxes).all():
                raise UtrackError("array contains NaN or inf box coordinates")
            boxes = convert_boxes(boxes, box_format, "xyxy")  # type: ignore[arg-type]
        labels = arr[:, 5] if arr.shape[1] == 6 else None
        return cls(
            boxes=boxes,
            scores=arr[:, 4],
            labels=cast("IntArray", labels),
            covariances=cast("FloatArray | None", covariances),
        )

    @classmethod
    def concatenate(cls, parts: Iterable[Detections]) -> Detections:
        """Concatenate several ``Detections`` row-wise.

        Parameters
        ----------
        parts : iterable of Detections
            The frames' parts, in order (e.g. one per camera or per detector).

        Returns
        -------
        Detections
            N = sum of the parts' lengths. Covariances are kept only if every part with
            rows has them; extras only those present in every part with rows (an empty part
            constrains nothing). No parts give an empty result.

        Raises
        ------
        UtrackError
            If a part is not a ``Detections`` or a shared extra has different trailing
            shapes.

        Examples
        --------
        >>> a = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5])
        >>> len(Detections.concatenate([a, a, Detections.empty()]))
        2
        """
        items = list(parts)
        if not items:
            return cls.empty()
        for i, p in enumerate(items):
            if not isinstance(p, Detections):
                raise UtrackError(f"parts[{i}] is {type(p).__name__}, not Detections")
        # An empty part (a camera or detector with nothing this frame) constrains nothing:
        # only the parts with rows decide which covariances and extras the result keeps.
        deciding = [p for p in items if len(p)] or items
        covs = None
        if all(p.covariances is not None for p in deciding):
            covs = np.concatenate([p.covariances for p in deciding])
        keys = set(deciding[0].extras).intersection(*(p.extras for p in deciding[1:]))
        extras = {}
        for k in sorted(keys):
            try:
                extras[k] = np.concatenate([p.extras[k] for p in deciding])
            except ValueError as exc:
                raise UtrackError(f"extra field {k!r} cannot be concatenated: {exc}") from None
        return cls.trusted(
            np.concatenate([p.boxes for p in deciding]),
            np.concatenate([p.scores for p in deciding]),
            np.concatenate([p.labels for p in deciding]),
            covs,
            extras,
        )

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return int(self.boxes.shape[0])

    @property
    def has_covariances(self) -> bool:
        """Whether the rows carry box covariances."""
        return self.covariances is not None

    def __getitem__(
        self, index: int | np.integer[Any] | slice | Sequence[int] | npt.NDArray[Any]
    ) -> Any:
        """Row view for an int; ``Detections`` for a slice, an index array or a mask.

        Boolean masks must have length N; 1-D integer arrays and lists select (and may
        reorder or repeat) rows. Bare booleans are rejected (they are not row numbers).
        """
        if isinstance(index, (bool, np.bool_)):
            raise IndexError("a bare bool is not a row index; use a boolean mask of length N")
        if isinstance(index, (int, np.integer)):
            i = int(index)
            n = len(self)
            if not -n <= i < n:
                raise IndexError(f"detection index {i} out of range for {n} detections")
            cov = None if self.covariances is None else self.covariances[i]
            return Detection(self.boxes[i], float(self.scores[i]), int(self.labels[i]), cov)
        if not isinstance(index, slice):
            idx = np.asarray(index)
            if idx.dtype == np.bool_:
                if idx.shape != (len(self),):
                    raise IndexError(
                        f"boolean mask must have shape ({len(self)},), got {idx.shape}"
                    )
            elif idx.size == 0:
                idx = idx.astype(np.int64).reshape(0)
            elif not np.issubdtype(idx.dtype, np.integer):
                raise IndexError(f"index must be int, slice, mask or int array, got {idx.dtype}")
            elif idx.ndim != 1:
                raise IndexError(f"integer index arrays must be 1-D, got shape {idx.shape}")
            index = idx
        return Detections.trusted(
            self.boxes[index],
            self.scores[index],
            self.labels[index],
            None if self.covariances is None else self.covariances[index],
            {k: v[index] for k, v in self.extras.items()},
        )

    def __iter__(self) -> Any:
        return (self[i] for i in range(len(self)))

    def __reduce__(self) -> tuple[Any, ...]:
        # Copies and pickles (e.g. a detector process handing frames to a tracker process)
        # carry the arrays as they are, bit for bit: they were checked when this object was
        # built (or come from a producer that guarantees them), and re-checking could
        # change them (the native reader keeps covariances "as written", which the
        # constructor would repair). The read-only view of `extras` is passed as a dict.
        extras = dict(self.extras) if self.extras else None
        return (Detections.trusted, (self.boxes, self.scores, self.labels, self.covariances,
                                     extras))

    def __repr__(self) -> str:
        cov = "with" if self.has_covariances else "without"
        extra = f", extras={sorted(self.extras)}" if self.extras else ""
        return f"Detections(n={len(self)}, {cov} covariances{extra})"

    def to_array(self) -> FloatArray:
        """Return the rows as one array (the inverse of :meth:`from_array`).

        Returns
        -------
        ndarray of float64, shape (N, 6)
            ``[x1, y1, x2, y2, score, label]``; covariances and extras are not included.
        """
        return np.column_stack([self.boxes, self.scores, self.labels.astype(np.float64)])

    def with_covariances(self, covariances: npt.ArrayLike | None) -> Detections:
        """Return a copy with other covariances (validated), or without any.

        Parameters
        ----------
        covariances : array_like, shape (N, 4, 4) or (N, 4), or None
            As in the constructor; (N, 4) variances become diagonal covariances.

        Returns
        -------
        Detections
            The same boxes, scores, labels and extras (shared, they are read-only).

        Raises
        ------
        UtrackError
            If the covariances are invalid (see ``docs/input_policy.md``).
        """
        covs = (
            None if covariances is None
            else _owned(as_covariances(covariances, len(self)), covariances)
        )
        return Detections.trusted(self.boxes, self.scores, self.labels, covs, dict(self.extras))

    def equals(self, other: Detections) -> bool:
        """Exact equality of every array (NaN-free by construction).

        Parameters
        ----------
        other : Detections
            The detections to compare with.

        Returns
        -------
        bool
            True iff both have the same rows, covariances (or both none) and extras.
        """
        if not isinstance(other, Detections) or len(self) != len(other):
            return False
        if (self.covariances is None) != (other.covariances is None):
            return False
        same = (
            np.array_equal(self.boxes, other.boxes)
            and np.array_equal(self.scores, other.scores)
            and np.array_equal(self.labels, other.labels)
        )
        if self.covariances is not None and other.covariances is not None:
            same = same and np.array_equal(self.covariances, other.covariances)
        return bool(same) and set(self.extras) == set(other.extras) and all(
            np.array_equal(v, other.extras[k]) for k, v in self.extras.items()
        )

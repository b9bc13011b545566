"""Finished tracks of one sequence as one struct of arrays (the input of every refinement)."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ..errors import UtrackError
from ..tracks import Tracks

__all__ = ["ORIGIN_FILLED", "ORIGIN_TRACKER", "TrackResults"]

#: ``origin`` of a row the tracker reported.
ORIGIN_TRACKER = 0
#: ``origin`` of a row added by refinement (interpolation or the smoother's gap filling).
ORIGIN_FILLED = 1


class _FrameRows(Protocol):  # Tracks or io.Annotations
    @property
    def ids(self) -> IntArray: ...
    @property
    def boxes(self) -> FloatArray: ...
    @property
    def scores(self) -> FloatArray: ...
    @property
    def labels(self) -> IntArray: ...


def _ro(arr: npt.NDArray[Any]) -> npt.NDArray[Any]:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class TrackResults:
    """All rows of a tracker's output for one sequence, in output order.

    Attributes
    ----------
    frames : ndarray of int64, shape (R,)
        Frame of each row (MOT frame numbers, from 1).
    ids : ndarray of int64, shape (R,)
        Track id of each row; an id appears at most once per frame.
    boxes : ndarray of float64, shape (R, 4)
        xyxy boxes, pixels.
    scores : ndarray of float64, shape (R,)
        Score column (the last detection's score; ``-1`` where unknown).
    labels : ndarray of int64, shape (R,)
        Class of each row.
    covariances : ndarray of float64, shape (R, 4, 4), or None
        Box covariances over ``(x1, y1, x2, y2)`` in pixels squared (the tracker's state
        covariance); None for results read from a MOTChallenge file.
    origin : ndarray of int64, shape (R,)
        :data:`ORIGIN_TRACKER` for rows the tracker reported, :data:`ORIGIN_FILLED` for
        rows refinement added.
    detection_index : ndarray of int64, shape (R,)
        Row of that frame's detections (``-1`` when coasting, filled or unknown).

    Raises
    ------
    UtrackError
        On inconsistent shapes, non-finite boxes, or an id repeated within a frame.

    Examples
    --------
    >>> r = TrackResults.from_arrays([1, 2], [7, 7], [[0, 0, 2, 4], [1, 0, 3, 4]])
    >>> len(r), r.track_ids().tolist(), [f for f, _ in r.to_frames()]
    (2, [7], [1, 2])
    """

    frames: IntArray
    ids: IntArray
    boxes: FloatArray
    scores: FloatArray
    labels: IntArray
    covariances: FloatArray | None
    origin: IntArray
    detection_index: IntArray

    def __post_init__(self) -> None:
        n = np.shape(self.frames)[0] if np.ndim(self.frames) == 1 else -1
        shapes = {
            "frames": (n,), "ids": (n,), "boxes": (n, 4), "scores": (n,), "labels": (n,),
            "origin": (n,), "detection_index": (n,),
        }  # fmt: skip
        if self.covariances is not None:
            shapes["covariances"] = (n, 4, 4)
        for name, shape in shapes.items():
            value = getattr(self, name)
            if np.shape(value) != shape or n < 0:
                raise UtrackError(f"TrackResults.{name} must have shape {shape}, got "
                                  f"{np.shape(value)}")
            _ro(value)
        if not np.isfinite(self.boxes).all():
            raise UtrackError("TrackResults.boxes contains NaN or inf")
        key = np.stack([self.frames, self.ids], axis=1)
        if n and len(np.unique(key, axis=0)) != n:
            raise UtrackError("TrackResults: a track id appears twice in one frame")

    @classmethod
    def from_arrays(
        cls,
        frames: npt.ArrayLike,
        ids: npt.ArrayLike,
        boxes: npt.ArrayLike,
        *,
        scores: npt.ArrayLike | None = None,
        labels: npt.ArrayLike | None = None,
        covariances: npt.ArrayLike | None = None,
        origin: npt.ArrayLike | None = None,
        detection_index: npt.ArrayLike | None = None,
    ) -> TrackResults:
        """Build from column arrays (copied); omitted columns take their defaults.

        Parameters
        ----------
        frames, ids : array_like of int, shape (R,)
        boxes : array_like, shape (R, 4)
            xyxy pixels.
        scores : array_like, shape (R,), optional
            Default ``-1``.
        labels : array_like of int, shape (R,), optional
            Default 0.
        covariances : array_like, shape (R, 4, 4), optional
            Pixels squared, over xyxy.
        origin, detection_index : array_like of int, shape (R,), optional
            Default :data:`ORIGIN_TRACKER` and ``-1``.

        Returns
        -------
        TrackResults
        """
        f = np.array(frames, dtype=np.int64).reshape(-1)
        n = len(f)
        b = np.array(boxes, dtype=np.float64).reshape(n, 4) if n else np.zeros((0, 4))

        def col(value: npt.ArrayLike | None, default: float, dtype: Any) -> Any:
            if value is None:
                return np.full(n, default, dtype=dtype)
            return np.array(value, dtype=dtype).reshape(-1)

        covs = None if covariances is None else np.array(covariances, dtype=np.float64)
        return cls(
            frames=f,
            ids=col(ids, 0, np.int64),
            boxes=b,
            scores=col(scores, -1.0, np.float64),
            labels=col(labels, 0, np.int64),
            covariances=None if covs is None else covs.reshape(n, 4, 4),
            origin=col(origin, ORIGIN_TRACKER, np.int64),
            detection_index=col(detection_index, -1, np.int64),
        )

    @classmethod
    def from_frames(cls, pairs: Iterable[tuple[int, _FrameRows]]) -> TrackResults:
        """Collect ``(frame, Tracks)`` pairs (or ``(frame, Annotations)`` from a reader).

        Parameters
        ----------
        pairs : iterable of (int, Tracks or Annotations)
            A tracker's output (e.g. :func:`~utrack_core.io.runner.track_frames`) or
            :func:`~utrack_core.io.read_mot_results`. Covariances are kept when every
            frame has them (:class:`~utrack_core.Tracks` always does).

        Returns
        -------
        TrackResults
        """
        items = [(int(f), rows) for f, rows in pairs if len(rows.ids)]
        if not items:
            return cls.from_arrays([], [], np.zeros((0, 4)), covariances=np.zeros((0, 4, 4)))
        covs: list[FloatArray] | None = []
        dets: list[IntArray] = []
        for _, rows in items:
            cov = getattr(rows, "covariances", None)
            if covs is not None and cov is not None:
                covs.append(np.asarray(cov))
            else:
                covs = None
            idx = getattr(rows, "detection_index", None)
            dets.append(np.full(len(rows.ids), -1) if idx is None else np.asarray(idx))
        return cls.from_arrays(
            np.concatenate([np.full(len(r.ids), f) for f, r in items]),
            np.concatenate([r.ids for _, r in items]),
            np.concatenate([r.boxes for _, r in items]),
            scores=np.concatenate([r.scores for _, r in items]),
            labels=np.concatenate([r.labels for _, r in items]),
            covariances=None if covs is None else np.concatenate(covs),
            detection_index=np.concatenate(dets),
        )

    def __len__(self) -> int:
        return len(self.frames)

    def take(self, index: npt.ArrayLike) -> TrackResults:
        """Rows at `index` (int positions or a boolean mask), in that order."""
        i = np.asarray(index)
        return TrackResults(
            frames=self.frames[i], ids=self.ids[i], boxes=self.boxes[i], scores=self.scores[i],
            labels=self.labels[i],
            covariances=None if self.covariances is None else self.covariances[i],
            origin=self.origin[i], detection_index=self.detection_index[i],
        )  # fmt: skip

    def replace_columns(self, **columns: Any) -> TrackResults:
        """Return a copy with some columns replaced (same length)."""
        fields = {name: getattr(self, name) for name in self.__dataclass_fields__}
        fields.update(columns)
        return TrackResults(**fields)

    def track_ids(self) -> IntArray:
        """Sorted unique track ids (K,)."""
        return np.unique(self.ids)

    def to_frames(self) -> Iterator[tuple[int, Tracks]]:
        """Yield ``(frame, Tracks)`` in increasing frame order, rows in their order here.

        Rows without covariances get zeros (:class:`~utrack_core.Tracks` needs them).
        """
        order = np.argsort(self.frames, kind="stable")
        frames = self.frames[order]
        starts = np.flatnonzero(np.diff(frames, prepend=-1))
        bounds = [*starts.tolist(), len(frames)]
        covs = self.covariances if self.covariances is not None else np.zeros((len(self), 4, 4))
        for a, b in itertools.pairwise(bounds):
            i = order[a:b]
            yield int(frames[a]), Tracks(
                ids=self.ids[i].copy(), boxes=self.boxes[i].copy(), covariances=covs[i].copy(),
                scores=self.scores[i].copy(), labels=self.labels[i].copy(),
                detection_index=self.detection_index[i].copy(),
            )  # fmt: skip

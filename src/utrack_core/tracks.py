"""Tracker output of one frame: an immutable struct of arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray, IntArray
from .errors import UtrackError

__all__ = ["Track", "Tracks"]


class Track(NamedTuple):
    """One row of :class:`Tracks` (a convenience view).

    Attributes
    ----------
    id : int
        Track id.
    box : ndarray of float64, shape (4,)
        xyxy, pixels.
    covariance : ndarray of float64, shape (4, 4)
        Over ``(x1, y1, x2, y2)``, pixels squared.
    score : float
        Score of the last detection (-1 where the tracker has none).
    label : int
        Class id.
    detection_index : int
        Row of this frame's detections, -1 when coasting.
    """

    id: int
    box: FloatArray
    covariance: FloatArray
    score: float
    label: int
    detection_index: int


def _ro(arr: npt.NDArray[Any]) -> npt.NDArray[Any]:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Tracks:
    """The tracks a tracker reports for one frame, as arrays over K rows.

    Attributes
    ----------
    ids : ndarray of int64, shape (K,)
        Track ids, unique within a frame and never reused by one tracker (from 1).
    boxes : ndarray of float64, shape (K, 4)
        xyxy pixel boxes as the tracker reports them (ByteTrack: the Kalman posterior;
        OC-SORT: the last observation, as the official implementations do).
    covariances : ndarray of float64, shape (K, 4, 4)
        The state covariance mapped to xyxy (pixels squared).
    scores : ndarray of float64, shape (K,)
        Score of the detection the track was last updated with (-1 where the reference
        tracker has none, i.e. OC-SORT tracks born this frame).
    labels : ndarray of int64, shape (K,)
        Class of the track.
    detection_index : ndarray of int64, shape (K,)
        Row of this frame's input ``Detections`` that updated the track; -1 when the track
        was not updated this frame.

    Raises
    ------
    UtrackError
        If the arrays do not share the leading length K or have the wrong trailing shapes.

    Notes
    -----
    The arrays are not copied (trackers build them fresh every frame) but are made
    read-only, so do not pass arrays you still intend to write to. A tracker may map its
    covariances on their first read instead of every frame (NumPy ByteTrack does, from a
    snapshot of that frame's states): the value is the same, whenever it is read.

    Examples
    --------
    >>> t = Tracks(ids=np.array([3, 7]), boxes=np.array([[0., 0., 2., 2.], [1., 1., 4., 5.]]),
    ...            covariances=np.zeros((2, 4, 4)), scores=np.array([0.9, 0.8]),
    ...            labels=np.zeros(2, dtype=np.int64), detection_index=np.array([0, -1]))
    >>> t[1].id, t[t.detection_index >= 0].ids.tolist(), len(Tracks.empty())
    (7, [3], 0)
    """

    ids: IntArray
    boxes: FloatArray
    covariances: FloatArray
    scores: FloatArray
    labels: IntArray
    detection_index: IntArray

    def __post_init__(self) -> None:
        k = np.shape(self.ids)[0] if np.ndim(self.ids) == 1 else -1
        expected = {
            "ids": (k,),
            "boxes": (k, 4),
            "covariances": (k, 4, 4),
            "scores": (k,),
            "labels": (k,),
            "detection_index": (k,),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                value = np.asarray(value)
                object.__setattr__(self, name, value)
            if value.shape != shape or k < 0:
                want = "(K,)" if k < 0 else str(shape)
                raise UtrackError(f"Tracks.{name} must have shape {want}, got {value.shape}")
            _ro(value)

    @classmethod
    def _trusted(
        cls,
        ids: IntArray,
        boxes: FloatArray,
        covariances: FloatArray,
        scores: FloatArray,
        labels: IntArray,
        detection_index: IntArray,
    ) -> Tracks:
        """Build from arrays a tracker made this frame, skipping the shape checks.

        For the trackers' per-frame output only: the arrays must already have the
        documented dtypes and shapes (tests/trackers check every frame's output through
        the public constructor's rules); they are made read-only as in ``__init__``.
        """
        out = object.__new__(cls)
        for name, value in (
            ("ids", ids), ("boxes", boxes), ("covariances", covariances), ("scores", scores),
            ("labels", labels), ("detection_index", detection_index),
        ):
            value.flags.writeable = False
            object.__setattr__(out, name, value)
        return out

    @classmethod
    def empty(cls) -> Tracks:
        """Return a frame without tracks.

        Returns
        -------
        Tracks
            K = 0, every array with its trailing shape ((0, 4), (0, 4, 4), ...).
        """
        return cls(
            ids=np.zeros(0, dtype=np.int64),
            boxes=np.zeros((0, 4)),
            covariances=np.zeros((0, 4, 4)),
            scores=np.zeros(0),
            labels=np.zeros(0, dtype=np.int64),
            detection_index=np.zeros(0, dtype=np.int64),
        )

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def __getitem__(self, index: int | slice | npt.NDArray[Any]) -> Any:
        """Row view for an int; ``Tracks`` for a slice, mask or index array."""
        if isinstance(index, (int, np.integer)):
            i = int(index)
            return Track(
                int(self.ids[i]),
                self.boxes[i],
                self.covariances[i],
                float(self.scores[i]),
                int(self.labels[i]),
                int(self.detection_index[i]),
            )
        return Tracks(
            ids=self.ids[index],
            boxes=self.boxes[index],
            covariances=self.covariances[index],
            scores=self.scores[index],
            labels=self.labels[index],
            detection_index=self.detection_index[index],
        )

    def __iter__(self) -> Any:
        return (self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return f"Tracks(n={len(self)}, ids={self.ids.tolist()})"

    def __reduce__(self) -> tuple[Any, ...]:
        # A copy or an unpickled frame is a plain Tracks with read-only arrays, as built.
        return (Tracks._trusted, (self.ids, self.boxes, self.covariances, self.scores,
                                  self.labels, self.detection_index))


"""Tracker output of one frame: an immutable struct of arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray, IntArray

__all__ = ["Track", "Tracks"]


class Track(NamedTuple):
    """One row of :class:`Tracks` (a convenience view)."""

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
    """

    ids: IntArray
    boxes: FloatArray
    covariances: FloatArray
    scores: FloatArray
    labels: IntArray
    detection_index: IntArray

    def __post_init__(self) -> None:
        for name in ("ids", "boxes", "covariances", "scores", "labels", "detection_index"):
            _ro(getattr(self, name))

    @classmethod
    def empty(cls) -> Tracks:
        """Return a frame without tracks."""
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

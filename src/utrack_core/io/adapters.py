"""Converters between ``Detections`` / ``Tracks`` and the detection types of other libraries.

Meet a pipeline where it already is: roboflow ``supervision`` (``sv.Detections``),
``ultralytics`` (``Results``) and boxmot-style ``(N, 6)`` arrays. Importing this module
imports nothing beyond NumPy; :func:`to_supervision` imports ``supervision`` when called,
and the readers only look at attributes (duck typing), so they accept any object with the
same layout.

Every reader returns the core's convention: boxes ``(N, 4)`` float64 xyxy pixels, scores
``(N,)`` in [0, 1], labels ``(N,)`` int64 and, when given, covariances ``(N, 4, 4)`` over
``(x1, y1, x2, y2)`` in pixels squared. Validation is :class:`~utrack_core.Detections`'s:
a bad row raises :class:`~utrack_core.UtrackError` naming the field and the row.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ..detections import Detections
from ..errors import UtrackError
from ..tracks import Tracks

__all__ = ["COVARIANCE_KEY", "from_numpy", "from_supervision", "from_ultralytics", "to_supervision"]

#: Key of the ``(N, 4, 4)`` covariances in ``sv.Detections.data`` (read and written here).
COVARIANCE_KEY = "covariance"


def _numpy(value: Any, name: str) -> npt.NDArray[Any]:
    """Return `value` as a NumPy array, moving a torch tensor to the CPU first."""
    if hasattr(value, "detach"):  # torch.Tensor, without importing torch
        value = value.detach()
    if hasattr(value, "cpu") and not isinstance(value, np.ndarray):
        value = value.cpu()
    if hasattr(value, "numpy") and not isinstance(value, np.ndarray):
        value = value.numpy()
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise UtrackError(f"{name} is not an array: {exc}") from None


def from_supervision(detections: Any, covariances: npt.ArrayLike | None = None) -> Detections:
    """Convert a ``supervision.Detections`` to :class:`~utrack_core.Detections`.

    Parameters
    ----------
    detections : supervision.Detections
        Reads ``xyxy`` (N, 4) xyxy pixels, ``confidence`` (N,) and ``class_id`` (N,) (None:
        every row class 0). Any object with these attributes works.
    covariances : array_like, shape (N, 4, 4) or (N, 4), optional
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared (or per-coordinate
        variances). Default: ``detections.data["covariance"]`` when present (what
        :func:`to_supervision` writes), else none, and the uncertainty extensions fall
        back to their baselines.

    Returns
    -------
    Detections
        N rows in the input's order.

    Raises
    ------
    UtrackError
        If ``confidence`` is None (trackers need scores: set it, e.g. to ones, when your
        boxes have none), or a field has a wrong shape or invalid values.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> sv_like = SimpleNamespace(xyxy=np.array([[0., 0., 10., 20.]]),
    ...                           confidence=np.array([0.9]), class_id=None, data={})
    >>> from_supervision(sv_like).boxes.tolist()
    [[0.0, 0.0, 10.0, 20.0]]
    """
    xyxy = _numpy(getattr(detections, "xyxy", None), "detections.xyxy")
    if xyxy.ndim == 0:
        raise UtrackError(
            f"from_supervision needs an sv.Detections (with .xyxy), got {type(detections).__name__}"
        )
    confidence = getattr(detections, "confidence", None)
    if confidence is None:
        if len(xyxy) == 0:
            confidence = np.zeros(0)
        else:
            raise UtrackError(
                "detections.confidence is None: trackers need a score per box "
                "(set detections.confidence, e.g. np.ones(len(detections)))"
            )
    class_id = getattr(detections, "class_id", None)
    labels = None if class_id is None else _numpy(class_id, "detections.class_id")
    if covariances is None:
        data = getattr(detections, "data", None) or {}
        covariances = data.get(COVARIANCE_KEY)
    return Detections(
        boxes=xyxy,
        scores=_numpy(confidence, "detections.confidence"),
        labels=cast("IntArray", labels),
        covariances=cast("FloatArray | None", covariances),
    )


def to_supervision(tracks: Tracks, *, detections: Detections | None = None) -> Any:
    """Convert a tracker's :class:`~utrack_core.Tracks` to a ``supervision.Detections``.

    Parameters
    ----------
    tracks : Tracks
        One frame of tracker output (K rows).
    detections : Detections, optional
        The frame's input to ``tracker.update``: fills the score of tracks that have none
        (OC-SORT tracks born this frame report -1, as the reference code does) from the
        detection that made them, ``detections.scores[tracks.detection_index]``.

    Returns
    -------
    supervision.Detections
        ``xyxy`` (K, 4) float64 xyxy pixels, ``tracker_id`` (K,) int64, ``confidence``
        (K,) float64 in [0, 1], NaN where the track has no score (a newborn OC-SORT track
        without `detections`; never the tracker's -1 placeholder, which supervision would
        show and filter as a real score), ``class_id`` (K,) int64, and in ``data``:
        ``"covariance"`` (K, 4, 4) pixels squared and ``"detection_index"`` (K,) (input
        row that updated the track, -1 when coasting). The arrays are writable copies.

    Raises
    ------
    TypeError
        If `tracks` is not a ``Tracks`` or `detections` not a ``Detections``.
    UtrackError
        If a ``detection_index`` of `tracks` is not a row of `detections`.
    ImportError
        If ``supervision`` is not installed (``pip install supervision``).

    Examples
    --------
    >>> sv_tracks = to_supervision(Tracks.empty())
    >>> len(sv_tracks), sv_tracks.tracker_id.shape
    (0, (0,))
    """
    if not isinstance(tracks, Tracks):
        raise TypeError(f"to_supervision expects utrack_core.Tracks, got {type(tracks).__name__}")
    try:
        import supervision as sv
    except ImportError as exc:
        raise ImportError(
            "to_supervision needs the 'supervision' package: pip install supervision"
        ) from exc
    return sv.Detections(
        xyxy=np.array(tracks.boxes),
        confidence=_track_confidences(tracks, detections),
        class_id=np.array(tracks.labels),
        tracker_id=np.array(tracks.ids),
        data={
            COVARIANCE_KEY: np.array(tracks.covariances),
            "detection_index": np.array(tracks.detection_index),
        },
    )


def _track_confidences(tracks: Tracks, detections: Detections | None) -> FloatArray:
    """(K,) scores of `tracks`; the -1 "no score" placeholder becomes the detection's or NaN."""
    scores = np.array(tracks.scores, dtype=np.float64)
    missing = scores < 0.0  # valid scores lie in [0, 1]; -1 is the trackers' placeholder
    if detections is not None:
        if not isinstance(detections, Detections):
            raise TypeError(
                f"to_supervision(detections=...) expects utrack_core.Detections, got "
                f"{type(detections).__name__}"
            )
        rows = tracks.detection_index
        if np.any(rows >= len(detections)):
            raise UtrackError(
                f"tracks.detection_index reaches row {int(rows.max())} but detections has "
                f"{len(detections)} rows; pass the Detections given to this frame's update"
            )
        fill = missing & (rows >= 0)
        scores[fill] = detections.scores[rows[fill]]
        missing &= ~fill
    scores[missing] = np.nan
    return scores


def from_ultralytics(result: Any, covariances: npt.ArrayLike | None = None) -> Detections:
    """Convert the boxes of an ``ultralytics`` ``Results`` to :class:`~utrack_core.Detections`.

    Parameters
    ----------
    result : ultralytics.engine.results.Results or its ``.boxes``
        One image's result of a detection model (``model(img)[0]``). Reads
        ``boxes.xyxy`` (N, 4) in the original image's pixels, ``boxes.conf`` (N,) and
        ``boxes.cls`` (N,); torch tensors are moved to the CPU (torch is never imported
        here).
    covariances : array_like, shape (N, 4, 4) or (N, 4), optional
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared, if your model has them
        (ultralytics models do not).

    Returns
    -------
    Detections
        N rows in the result's order; labels are ultralytics' class indices.

    Raises
    ------
    UtrackError
        If the result has no detection boxes (a classification, pose-only or oriented-box
        result), or a field is invalid.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> boxes = SimpleNamespace(xyxy=np.array([[5., 5., 20., 40.]]), conf=np.array([0.8]),
    ...                         cls=np.array([0.]))
    >>> from_ultralytics(SimpleNamespace(boxes=boxes)).labels.tolist()
    [0]
    """
    boxes = getattr(result, "boxes", result)
    if boxes is None or not all(hasattr(boxes, a) for a in ("xyxy", "conf", "cls")):
        raise UtrackError(
            f"from_ultralytics needs a Results with detection boxes (.boxes.xyxy, .conf, "
            f".cls), got {type(result).__name__} with boxes={type(boxes).__name__}; "
            "oriented boxes (.obb) are not supported"
        )
    return Detections(
        boxes=_numpy(boxes.xyxy, "boxes.xyxy"),
        scores=_numpy(boxes.conf, "boxes.conf"),
        labels=_numpy(boxes.cls, "boxes.cls"),
        covariances=cast("FloatArray | None", covariances),
    )


def from_numpy(array: npt.ArrayLike, covariances: npt.ArrayLike | None = None) -> Detections:
    """Convert boxmot-style rows ``[x1, y1, x2, y2, score, class]`` to ``Detections``.

    Parameters
    ----------
    array : array_like, shape (N, 6) or (N, 5)
        xyxy pixel boxes, score in [0, 1] and an integral class id (without the class
        column every row is class 0, as ByteTrack's ``(N, 5)`` input).
    covariances : array_like, shape (N, 4, 4) or (N, 4), optional
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared.

    Returns
    -------
    Detections

    Raises
    ------
    UtrackError
        On a wrong shape or an invalid row. This is
        :meth:`Detections.from_array <utrack_core.Detections.from_array>` with xyxy boxes.

    Examples
    --------
    >>> from_numpy([[10, 20, 30, 40, 0.8, 2]]).labels.tolist()
    [2]
    """
    return Detections.from_array(array, box_format="xyxy", covariances=covariances)

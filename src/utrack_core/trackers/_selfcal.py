"""ByteTrack's hook of :class:`utrack_core.consistency.OnlineNoiseScale` (covariance_scale).

Kept out of bytetrack.py: the tracker calls :func:`observe_matches` once per frame, after
its association and before its Kalman update, and multiplies the detector R by the
returned scale.
"""

from __future__ import annotations

from typing import Literal

from .._typing import FloatArray, IntArray
from ..boxes import _iou_pairs_trusted
from ..consistency import OnlineNoiseScale
from . import _np_track
from ._np_geom import det_noise


def observe_matches(
    est: OnlineNoiseScale,
    mean: FloatArray,
    cov: FloatArray,
    rows: IntArray,
    boxes: FloatArray,
    scores: FloatArray,
    covs: FloatArray,
    det_idx: IntArray,
    mode: Literal["jacobian", "released"],
    base_scale: float,
) -> float:
    """Feed the confident pairs among (`rows`, `det_idx`) to `est`; return its new scale.

    `mean` (T, 8) / `cov` (T, 8, 8) are the tracks' *predicted* ``[cx, cy, a, h, ...]``
    states (before this frame's update); `boxes`, `scores`, `covs` the frame's detections
    (xyxy). The R the estimate scales is the detector's R times `base_scale`
    (``measurement_noise_scale``), so the two compose.
    """
    cfg = est.config
    conf = scores.take(det_idx) > cfg.min_score
    rows, det_idx = rows[conf], det_idx[conf]
    b = boxes.take(det_idx, 0)
    m = mean.take(rows, 0)
    overlap = _iou_pairs_trusted(_np_track.mean_to_xyxy(m), b) >= cfg.min_iou
    rows, det_idx, b, m = rows[overlap], det_idx[overlap], b[overlap], m[overlap]
    if len(rows) == 0:
        return est.scale
    R = det_noise(b, covs.take(det_idx, 0), "cxcyah", mode) * base_scale
    z = _np_track.det_xyah(b) - m[:, :4]
    return est.observe(z, cov.take(rows, 0)[:, :4, :4], R)

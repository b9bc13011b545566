"""Occlusion handling with the track's grown covariance (issue #27; docs/occlusion.md).

Two opt-in mechanisms of both trackers, driven by the squared Mahalanobis distance ``d2``
between a track's prediction (whose ``P`` grows while unobserved) and a detection, under
``H P H^T + R``: :func:`refind`, a last association stage between unmatched tracks and
unmatched high-score detections under a chi-square gate (an occluded person walking on is
re-found by its own track even at IoU 0), and :func:`inside_any`, the birth candidates
inside some track's ellipse (held back: the track, not a new id, should take them).
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..kalman import Gaussian, mahalanobis_sq
from ..matching import _solve_augment as solve_augment

__all__ = ["inside_any", "refind"]


def refind(
    proj: Gaussian,
    z: FloatArray,
    R: FloatArray,
    gate: float,
    solver: str,
    same_label: BoolArray | None = None,
) -> IntArray:
    """(track, detection) pairs (K, 2) minimising ``d2``, every pair with ``d2 < gate``.

    `proj` holds the tracks' predictions in measurement space (T, m) / (T, m, m), `z`
    (D, m) the detections and `R` (D, m, m) their noise; `same_label` (T, D) forbids
    pairs of different classes. Leaving a track or a detection unmatched costs half the
    gate, so any pair inside it is taken unless a better assignment competes for it.
    """
    if len(z) == 0 or len(proj.mean) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d2 = mahalanobis_sq(proj, z, R)
    cost = np.where(d2 < gate, d2, np.inf)
    if same_label is not None:
        cost = np.where(same_label, cost, np.inf)
    return solve_augment(cost, gate, solver)


def inside_any(proj: Gaussian, z: FloatArray, R: FloatArray, gate: float) -> BoolArray:
    """(D,) whether each detection lies within ``d2 <= gate`` of some track in `proj`."""
    if len(z) == 0 or len(proj.mean) == 0:
        return np.zeros(len(z), dtype=bool)
    return np.asarray((mahalanobis_sq(proj, z, R) <= gate).any(axis=0))


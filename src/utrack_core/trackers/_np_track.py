"""NumPy kernels of the trackers' box and state conversions and OC-SORT's first round.

The reference implementation of each kernel of :mod:`._numba._jit_track` (the numba back-end):
ByteTrack's ``[cx, cy, a, h]`` and OC-SORT's ``[cx, cy, s, r]`` conversions with the
reference trackers' rounding, the state covariances mapped to xyxy for the output, and
OC-SORT's ``k_previous_obs``, velocity directions and direction-consistency cost, and
ByteTrack's Kalman update from detections with covariances. The
trackers call them through their kernel set (:mod:`._backend`); this module imports
neither. Inputs are trusted (float64, documented shapes); nothing here validates.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_trusted as iou_dense
from ..boxes import _jac_to_xyxy
from ..kalman import update_rows
from ._np_geom import det_noise

__all__ = [
    "DIRECTION_EPS",
    "det_xyah",
    "direction",
    "first_round_cost",
    "mean_to_xyxy",
    "previous_obs",
    "sort_cov_to_xyxy",
    "update_xyah_dets",
    "x_to_xyxy",
    "xyah_cov_to_xyxy",
    "xyxy_to_z",
]

#: Added to the norm of a displacement before normalising it (reference literal).
DIRECTION_EPS = 1e-6
#: The constant entries of d(x1, y1, x2, y2) / d(cx, cy, a, h).
_JAC_XYAH_CONST = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, -0.5], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.5]]
)


def mean_to_xyxy(mean: FloatArray) -> FloatArray:
    """``STrack.tlbr`` of the reference: x1 = cx - a h / 2, x2 = x1 + a h (same rounding)."""
    out = np.empty((len(mean), 4))
    w = mean[:, 2] * mean[:, 3]
    h = mean[:, 3]
    np.subtract(mean[:, 0], w / 2, out=out[:, 0])
    np.subtract(mean[:, 1], h / 2, out=out[:, 1])
    np.add(w, out[:, 0], out=out[:, 2])
    np.add(h, out[:, 1], out=out[:, 3])
    return out


def det_xyah(boxes: FloatArray) -> FloatArray:
    """``tlwh_to_xyah`` of the reference: cx = x1 + w / 2, a = w / h.

    (K, 4) in Fortran order: built per coordinate (contiguous rows of a (4, K) array),
    which is also the order the block Kalman update reads the measurements in.
    """
    bt = boxes.T
    out = np.empty((4, len(boxes)))
    wh = bt[2:] - bt[:2]
    np.add(bt[:2], wh / 2, out=out[:2])
    np.divide(wh[0], wh[1], out=out[2])
    out[3] = wh[1]
    return out.T


def xyah_cov_to_xyxy(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    """State covariances of store rows `rows` mapped to xyxy (K, 4, 4), symmetrised.

    ``J P[:4, :4] J^T`` with ``J = d(x1, y1, x2, y2) / d(cx, cy, a, h)`` at each row's
    state (``x = cx -+ a h / 2``, ``y = cy -+ h / 2``); `mean` (T, 8), `cov` (T, 8, 8),
    or their leading (T, 4) and (T, 4, 4) parts.
    """
    m = mean[rows]
    J = np.empty((len(rows), 4, 4))
    J[:] = _JAC_XYAH_CONST
    half_h, half_a = 0.5 * m[:, 3], 0.5 * m[:, 2]
    J[:, 0, 2], J[:, 0, 3] = -half_h, -half_a
    J[:, 2, 2], J[:, 2, 3] = half_h, half_a
    covs: FloatArray = J @ cov[rows, :4, :4] @ J.swapaxes(1, 2)
    covs = covs + covs.swapaxes(1, 2)  # not in place: cheaper with a transposed operand
    covs *= 0.5
    return covs


def xyxy_to_z(b: FloatArray) -> FloatArray:
    """``convert_bbox_to_z``: [cx, cy, s, r] from xyxy (reference rounding)."""
    w = b[:, 2] - b[:, 0]
    h = b[:, 3] - b[:, 1]
    out = np.empty((len(b), 4))
    out[:, 0] = b[:, 0] + w / 2.0
    out[:, 1] = b[:, 1] + h / 2.0
    out[:, 2] = w * h
    out[:, 3] = w / h
    return out


def x_to_xyxy(mean: FloatArray) -> FloatArray:
    """``convert_x_to_bbox``: w = sqrt(s r), h = s / w; NaN where s r < 0."""
    out = np.empty((len(mean), 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.sqrt(mean[:, 2] * mean[:, 3])
        h = mean[:, 2] / w
    out[:, 0] = mean[:, 0] - w / 2.0
    out[:, 1] = mean[:, 1] - h / 2.0
    out[:, 2] = mean[:, 0] + w / 2.0
    out[:, 3] = mean[:, 1] + h / 2.0
    return out


def direction(from_boxes: FloatArray, to_boxes: FloatArray) -> FloatArray:
    """``speed_direction``: unit (dy, dx) between box centres, row by row."""
    cx1 = (from_boxes[:, 0] + from_boxes[:, 2]) / 2.0
    cy1 = (from_boxes[:, 1] + from_boxes[:, 3]) / 2.0
    cx2 = (to_boxes[:, 0] + to_boxes[:, 2]) / 2.0
    cy2 = (to_boxes[:, 1] + to_boxes[:, 3]) / 2.0
    dy, dx = cy2 - cy1, cx2 - cx1
    norm = np.sqrt(dy**2 + dx**2) + DIRECTION_EPS
    return np.stack([dy, dx], axis=1) / norm[:, None]


def previous_obs(
    last_obs: FloatArray,
    ring_obs: FloatArray,
    ring_age: IntArray,
    age: IntArray,
    rows: IntArray | None,
    delta_t: int,
) -> FloatArray:
    """Return ``k_previous_obs`` (K, 5) of `rows` (None = every row) from the store fields.

    The observation ``delta_t`` frames back, else the closest newer one, else the last
    one (-1s for tracks never observed). `last_obs` (T, 5), `ring_obs` (T, delta_t, 5):
    observations by ``age % delta_t``, `ring_age` (T, delta_t): their ages, `age` (T,).
    """
    last = last_obs if rows is None else last_obs[rows]
    ring_age = ring_age if rows is None else ring_age[rows]
    age = age if rows is None else age[rows]
    # Ages age - delta_t, ..., age - 1 (oldest first, the reference's search order) and
    # the ring slot each would occupy; a slot holds that observation iff its age matches.
    back = age[:, None] - np.arange(delta_t, 0, -1)[None, :]
    slot = back % delta_t
    at = np.arange(len(age))[:, None]
    hit = ring_age[at, slot] == back
    prev = last.copy()
    found = hit.any(axis=1)
    if found.any():
        rows_f = np.flatnonzero(found)
        first = hit[rows_f].argmax(axis=1)
        ring_rows = rows_f if rows is None else rows[rows_f]
        prev[rows_f] = ring_obs[ring_rows, slot[rows_f, first]]
    return prev


def sort_cov_to_xyxy(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    """State covariances of store rows `rows` mapped to xyxy (K, 4, 4), symmetrised.

    ``J P[:4, :4] J^T`` with ``J = d(x1, y1, x2, y2) / d(cx, cy, s, r)`` at each row's
    state, ``s`` and ``r`` clamped to at least 1e-12; `mean` (T, 7), `cov` (T, 7, 7).
    """
    z = mean[rows, :4]  # a copy (fancy index)
    z[:, 2:] = np.maximum(z[:, 2:], 1e-12)
    J = _jac_to_xyxy(z, "cxcysr")
    covs = J @ cov[rows, :4, :4] @ J.swapaxes(1, 2)
    out: FloatArray = 0.5 * (covs + covs.swapaxes(1, 2))
    return out


def first_round_cost(
    prev_all: FloatArray,
    hits: IntArray,
    has_velocity: BoolArray,
    velocity: FloatArray,
    det_boxes: FloatArray,
    det_scores: FloatArray,
    trk_boxes: FloatArray,
    inertia: float,
) -> tuple[FloatArray, FloatArray]:
    """Direction-consistency cost and IoU of the first association, both (D, T).

    `prev_all` (T, 5) is ``k_previous_obs`` of every track (:func:`previous_obs`),
    `hits` (T,), `has_velocity` (T,) and `velocity` (T, 2) (unit ``(dy, dx)``) the store
    fields, `det_boxes` (D, 4) / `det_scores` (D,) the detections, `trk_boxes` (T, 4) the
    predicted track boxes, all xyxy pixels.

    ``angle[d, t] = inertia * valid_t * (pi / 2 - arccos(cos)) / pi * score_d`` with
    ``cos`` between track t's velocity and the direction from its previous observation
    (``delta_t`` back) to detection d, in the reference's order of operations.
    """
    prev = prev_all
    never = hits <= 0
    if never.any():
        prev = prev_all.copy()
        prev[never] = -1.0
    cx1 = (det_boxes[:, 0] + det_boxes[:, 2]) / 2.0
    cy1 = (det_boxes[:, 1] + det_boxes[:, 3]) / 2.0
    cx2 = ((prev[:, 0] + prev[:, 2]) / 2.0)[:, None]
    cy2 = ((prev[:, 1] + prev[:, 3]) / 2.0)[:, None]
    dx = cx1[None, :] - cx2  # (T, D)
    dy = cy1[None, :] - cy2
    norm = np.sqrt(dx**2 + dy**2)
    norm += DIRECTION_EPS
    dx /= norm
    dy /= norm
    vel = np.where(has_velocity[:, None], velocity, 0.0)
    cos = vel[:, 1][:, None] * dx
    cos += vel[:, 0][:, None] * dy
    np.clip(cos, -1.0, 1.0, out=cos)
    angle = np.arccos(cos, out=cos)  # in [0, pi]: the reference's abs() is the identity
    np.subtract(np.pi / 2.0, angle, out=angle)
    angle /= np.pi
    # valid * diff * inertia: valid is 0 or 1, so one product with valid * inertia.
    weight = (prev[:, 4] >= 0).astype(np.float64) * inertia
    angle *= weight[:, None]
    cost = angle.T * det_scores[:, None]  # (D, T)
    iou = iou_dense(det_boxes, trk_boxes, 0.0)
    return cost, iou


def update_xyah_dets(
    mean: FloatArray,
    cov: FloatArray,
    rows: IntArray,
    boxes: FloatArray,
    covs: FloatArray,
    det_idx: IntArray,
    mode: Literal["jacobian", "released"],
    scale: float,
    obs_cov: FloatArray,
) -> None:
    """ByteTrack's update of the distinct rows `rows` by detections `det_idx`, in place.

    The measurements are ``[cx, cy, a, h]`` of ``boxes[det_idx]`` and their noise the
    detector covariances ``covs[det_idx]`` mapped by :func:`._np_geom.det_noise`
    (``"cxcyah"``, `mode`) times `scale`; then :func:`utrack_core.kalman.update_rows`, and
    the covariances are kept as the rows' last observation (``obs_cov[rows] =
    covs[det_idx]``). One call for what the numba back-end fuses
    (:func:`._numba._jit_kf.update_xyah_dets`).
    """
    b, c = boxes.take(det_idx, 0), covs.take(det_idx, 0)
    R = det_noise(b, c, "cxcyah", mode)
    update_rows(mean, cov, rows, det_xyah(b), R if scale == 1.0 else R * scale)
    obs_cov[rows] = c

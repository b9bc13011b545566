"""Batched Kalman filtering and RTS smoothing of whole tracks on a per-track frame grid.

All tracks of a sequence are filtered together: track ``t`` occupies row ``t`` of a
``(T, L)`` grid whose column ``k`` is frame ``first_t + k`` (or ``last_t - k`` when
reversed, for backward prediction), so one batched Kalman step serves every track at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import convert_box_covariances, convert_boxes
from ..kalman import Gaussian, XYAHMotionModel, update
from ._results import ORIGIN_TRACKER, TrackResults
from ._warps import FrameWarps
from .config import MeasurementSource

__all__ = ["TrackGrid", "forward_filter", "rts_smooth", "track_grid"]


@dataclass(frozen=True, slots=True)
class TrackGrid:
    """The observed rows of every track on a frame grid.

    Attributes
    ----------
    ids : (T,) track ids, ascending.
    first, last : (T,) first and last observed frame of each track.
    length : (T,) ``last - first + 1``.
    z : (T, L, 4) observed ``cx, cy, a, h`` (zeros where not observed).
    R : (T, L, 4, 4) or None, the rows' covariances over ``cx, cy, a, h``.
    observed : (T, L) whether the tracker reported the track there.
    row : (T, L) the row of `results` at that cell, -1 where none.
    reverse : grid columns run backwards in time.
    """

    ids: IntArray
    first: IntArray
    last: IntArray
    length: IntArray
    z: FloatArray
    R: FloatArray | None
    observed: BoolArray
    row: IntArray
    reverse: bool

    def frames(self) -> IntArray:
        """(T, L) frame of each cell."""
        k = np.arange(self.z.shape[1])
        return self.last[:, None] - k if self.reverse else self.first[:, None] + k


def track_grid(
    results: TrackResults,
    *,
    reverse: bool = False,
    noise: MeasurementSource = "fixed",
    select: IntArray | None = None,
) -> TrackGrid:
    """Place the tracker rows of `results` (those of the ids in `select`) on a grid."""
    keep = results.origin == ORIGIN_TRACKER
    if select is not None:
        keep &= np.isin(results.ids, select)
    rows = np.flatnonzero(keep)
    ids, t = np.unique(results.ids[rows], return_inverse=True)
    frames = results.frames[rows]
    n = len(ids)
    first = np.full(n, np.iinfo(np.int64).max)
    last = np.full(n, np.iinfo(np.int64).min)
    np.minimum.at(first, t, frames)
    np.maximum.at(last, t, frames)
    length = last - first + 1 if n else np.zeros(0, np.int64)
    width = int(length.max()) if n else 0
    k = (last[t] - frames) if reverse else (frames - first[t])
    z = np.zeros((n, width, 4))
    observed = np.zeros((n, width), dtype=np.bool_)
    row = np.full((n, width), -1, dtype=np.int64)
    boxes = results.boxes[rows]
    z[t, k] = convert_boxes(boxes, "xyxy", "cxcyah")
    observed[t, k] = True
    row[t, k] = rows
    R = None
    if noise == "covariance" and results.covariances is not None:
        R = np.zeros((n, width, 4, 4))
        R[t, k] = convert_box_covariances(results.covariances[rows], boxes, "xyxy", "cxcyah")
    return TrackGrid(ids, first, last, length, z, R, observed, row, reverse)


@dataclass(frozen=True, slots=True)
class Filtered:
    """Filtered (posterior) and predicted (prior) states on the grid, (T, L, 8[, 8])."""

    mean: FloatArray
    cov: FloatArray
    prior_mean: FloatArray
    prior_cov: FloatArray


def forward_filter(
    grid: TrackGrid, model: XYAHMotionModel, warps: FrameWarps | None = None
) -> Filtered:
    """Run the Kalman filter along every track of `grid` (one batched step per column).

    Column 0 is initiated as the tracker does (``model.initiate``); each later column is a
    one-frame prediction, updated where the track was observed. Where no row covariance
    is given, R is ByteTrack's height-proportional noise of the prior. With `warps`, each
    state is first moved into the next column's frame by the camera's warp (backwards in
    time for a reversed grid), as the trackers do before they predict.
    """
    n, width = grid.observed.shape
    mean = np.zeros((n, width, 8))
    cov = np.zeros((n, width, 8, 8))
    prior_mean, prior_cov = np.zeros_like(mean), np.zeros_like(cov)
    if not n:
        return Filtered(mean, cov, prior_mean, prior_cov)
    start = model.initiate(grid.z[:, 0], None if grid.R is None else grid.R[:, 0])
    mean[:, 0], cov[:, 0] = start.mean, start.cov
    prior_mean[:, 0], prior_cov[:, 0] = start.mean, start.cov
    H = model.H
    frames = grid.frames() if warps is not None else None
    for k in range(1, width):
        prev = Gaussian(mean[:, k - 1], cov[:, k - 1])
        if frames is not None and warps is not None:
            prev = warps.step(frames[:, k], grid.reverse).xyah(prev)
        prior = model.predict(prev)
        obs = grid.observed[:, k]
        R = model.fixed_measurement_noise(prior.mean) if grid.R is None else grid.R[:, k]
        R = np.where(obs[:, None, None], R, np.eye(4))  # finite stand-ins where unobserved
        z = np.where(obs[:, None], grid.z[:, k], prior.mean[:, :4])
        post = update(prior, z, R, H)
        mean[:, k] = np.where(obs[:, None], post.mean, prior.mean)
        cov[:, k] = np.where(obs[:, None, None], post.cov, prior.cov)
        prior_mean[:, k], prior_cov[:, k] = prior.mean, prior.cov
    return Filtered(mean, cov, prior_mean, prior_cov)


def rts_smooth(
    grid: TrackGrid, filtered: Filtered, model: XYAHMotionModel, warps: FrameWarps | None = None
) -> Gaussian:
    """Rauch-Tung-Striebel backward pass: smoothed means (T, L, 8) and covariances.

    ``C_k = P_k F^T (P_{k+1}^-)^-1`` (by a solve), ``x_k^s = x_k + C_k (x_{k+1}^s -
    x_{k+1}^-)``, ``P_k^s = P_k + C_k (P_{k+1}^s - P_{k+1}^-) C_k^T``; each track starts
    from its filtered state at its last column. With `warps` the transition is ``F J_{k+1}``
    (``J``: the warp's Jacobian; it commutes with ``F``), the model `forward_filter` ran.
    """
    mean, cov = filtered.mean.copy(), filtered.cov.copy()
    F = model.transition(1.0)
    frames = grid.frames() if warps is not None else None
    for k in range(grid.observed.shape[1] - 2, -1, -1):
        inside = (k < grid.length - 1)[:, None]
        pf = filtered.cov[:, k]
        Fk = F if frames is None or warps is None else (
            F @ warps.step(frames[:, k + 1], grid.reverse).xyah_jacobian())
        gain = np.linalg.solve(filtered.prior_cov[:, k + 1], Fk @ pf).swapaxes(-1, -2)
        m = filtered.mean[:, k] + np.einsum(
            "tij,tj->ti", gain, mean[:, k + 1] - filtered.prior_mean[:, k + 1]
        )
        c = pf + gain @ (cov[:, k + 1] - filtered.prior_cov[:, k + 1]) @ gain.swapaxes(-1, -2)
        mean[:, k] = np.where(inside, m, mean[:, k])
        cov[:, k] = np.where(inside[:, :, None], 0.5 * (c + c.swapaxes(-1, -2)), cov[:, k])
    return Gaussian(mean, cov)

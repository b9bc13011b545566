"""Kalman (Rauch-Tung-Striebel) smoothing of finished tracks, with gap filling."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import convert_box_covariances, convert_boxes
from ._filter import forward_filter, rts_smooth, track_grid
from ._results import ORIGIN_FILLED, ORIGIN_TRACKER, TrackResults
from ._warps import FrameWarps, as_frame_warps
from .config import RefineConfig
from .interpolate import _concat

__all__ = ["smooth_tracks"]


def _gap_cells(observed: BoolArray, length: IntArray, max_gap: int) -> BoolArray:
    """(T, L) cells inside a track, unobserved, in a run of at most `max_gap` such cells."""
    n, width = observed.shape
    inside = np.arange(width)[None, :] < length[:, None]
    missing = inside & ~observed
    # run id of each missing cell: observed cells before it; run length by counting
    run = np.cumsum(observed, axis=1)
    key = run + (width + 1) * np.arange(n)[:, None]
    sizes = np.bincount(key[missing], minlength=int(key.max()) + 1 if key.size else 0)
    out: BoolArray = missing & (sizes[key] <= max_gap) if key.size else missing
    return out


def _to_boxes(mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
    """States (N, 8), covariances (N, 8, 8) -> xyxy boxes (N, 4) and their covariances."""
    z = mean[:, :4]
    return convert_boxes(z, "cxcyah", "xyxy"), convert_box_covariances(
        cov[:, :4, :4], z, "cxcyah", "xyxy"
    )


def smooth_tracks(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> TrackResults:
    """Smooth every track with an RTS smoother and fill its short gaps.

    Parameters
    ----------
    results : TrackResults
        One sequence's rows. Only rows with ``origin == ORIGIN_TRACKER`` are measurements;
        rows an earlier step filled are replaced.
    config : RefineConfig, optional
        ``motion`` (ByteTrack's ``[cx, cy, a, h]`` constant-velocity model and noise),
        ``smooth_measurement_noise`` and ``smooth_max_gap``.
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps, ``camera_motion[f - 1]`` from MOT frame ``f - 1`` into
        ``f`` (a GMC file's lines, :func:`utrack_core.io.gmc.read_gmc`). The filter moves
        each state into the next frame's pixels before predicting, as the trackers do, so
        a gap is bridged by the object's motion plus the camera's. None, or identities
        only: the output without camera motion, bit for bit.

    Returns
    -------
    TrackResults
        Every tracker row with its smoothed box and covariance (xyxy, pixels squared:
        the smoothed state covariance of ``cx, cy, a, h`` through the conversion
        Jacobian), then one filled row (``origin == ORIGIN_FILLED``, score
        ``config.filled_score``) per frame of a gap of at most ``smooth_max_gap``
        frames, ordered by frame (stable).

    Notes
    -----
    The tracker's boxes are taken as measurements of the same motion model the tracker
    uses; each track is filtered forward from ByteTrack's initial state, then smoothed
    backwards (Rauch, Tung and Striebel, AIAA J. 3(8), 1965). All tracks run as one batch
    over a ``(tracks, frames)`` grid.

    Examples
    --------
    >>> r = TrackResults.from_arrays([1, 2, 4], [5, 5, 5], [[0, 0, 10, 20], [2, 0, 12, 20],
    ...     [6, 0, 16, 20]])
    >>> out = smooth_tracks(r)
    >>> out.frames.tolist(), out.origin.tolist(), out.covariances.shape
    ([1, 2, 3, 4], [0, 0, 1, 0], (4, 4, 4))
    """
    cfg = RefineConfig() if config is None else config
    tracker_rows = results.take(results.origin == ORIGIN_TRACKER)
    grid = track_grid(tracker_rows, noise=cfg.smooth_measurement_noise)
    if not len(grid.ids):
        return tracker_rows
    warps = as_frame_warps(camera_motion, int(grid.last.max()))
    smoothed = rts_smooth(grid, forward_filter(grid, cfg.motion, warps), cfg.motion, warps)
    obs = grid.observed
    boxes, covs = _to_boxes(smoothed.mean[obs], smoothed.cov[obs])
    new_boxes = tracker_rows.boxes.copy()
    new_covs = np.zeros((len(tracker_rows), 4, 4))
    if tracker_rows.covariances is not None:
        new_covs = tracker_rows.covariances.copy()
    new_boxes[grid.row[obs]] = boxes
    new_covs[grid.row[obs]] = covs
    kept = tracker_rows.replace_columns(boxes=new_boxes, covariances=new_covs)
    gaps = _gap_cells(obs, grid.length, cfg.smooth_max_gap)
    t = np.nonzero(gaps)[0]
    fill_boxes, fill_covs = _to_boxes(smoothed.mean[gaps], smoothed.cov[gaps])
    last_label = _last_labels(tracker_rows, grid.ids)
    filled = TrackResults.from_arrays(
        grid.frames()[gaps], grid.ids[t], fill_boxes, scores=np.full(len(t), cfg.filled_score),
        labels=last_label[t], covariances=fill_covs, origin=np.full(len(t), ORIGIN_FILLED),
    )  # fmt: skip
    both = _concat(kept, filled)
    return both.take(np.argsort(both.frames, kind="stable"))


def _last_labels(results: TrackResults, ids: IntArray) -> IntArray:
    """Label of each track id (ids ascending, as ``np.unique``)."""
    out = np.zeros(len(ids), dtype=np.int64)
    pos = np.searchsorted(ids, results.ids)
    out[pos] = results.labels  # a tracker keeps a track's class, so any row of it will do
    return out

"""Tracklet stitching: link a track that ends to one born later, by motion alone.

Answers the largest group of identity switches (a person re-found by a different track
after an occlusion, ``benchmarks/calibrated_variant.py --part switches``) without
appearance: the first track's forward prediction and the second's backward prediction
must agree in the Mahalanobis sense, with both covariances.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ..kalman import Gaussian, XYAHMotionModel
from ..matching import hungarian
from ._filter import forward_filter, track_grid
from ._results import TrackResults
from ._warps import FrameWarps, as_frame_warps
from .config import RefineConfig

__all__ = ["stitch_cost", "stitch_tracks"]


def _end_states(
    results: TrackResults, ids: IntArray, config: RefineConfig, warps: FrameWarps | None
) -> tuple[Gaussian, Gaussian, IntArray, IntArray]:
    """Return the filtered state at each track's last row (forward) and first row (backward)."""
    noise = config.smooth_measurement_noise
    fwd = track_grid(results, select=ids, noise=noise)
    bwd = track_grid(results, select=ids, noise=noise, reverse=True)
    f = forward_filter(fwd, config.motion, warps)
    b = forward_filter(bwd, config.motion, warps)
    t = np.arange(len(fwd.ids))
    end = Gaussian(f.mean[t, fwd.length - 1], f.cov[t, fwd.length - 1])
    start = Gaussian(b.mean[t, bwd.length - 1], b.cov[t, bwd.length - 1])
    return end, start, fwd.first, fwd.last


def _predict_steps(
    state: Gaussian,
    steps: IntArray,
    model: XYAHMotionModel,
    moves: tuple[FrameWarps, IntArray, bool] | None = None,
) -> Gaussian:
    """Predict each state its own number of frames ahead (steps >= 0).

    `moves`: the camera's warps, each state's frame and the direction (reverse: back in
    time); each step first warps the state into the next frame, as the filter does.
    """
    mean, cov = state.mean, state.cov
    for k in range(int(steps.max()) if len(steps) else 0):
        prev = Gaussian(mean, cov)
        if moves is not None:
            warps, at, reverse = moves
            prev = warps.step(at - k - 1 if reverse else at + k + 1, reverse).xyah(prev)
        nxt = model.predict(prev)
        go = k < steps
        mean = np.where(go[:, None], nxt.mean, mean)
        cov = np.where(go[:, None, None], nxt.cov, cov)
    return Gaussian(mean, cov)


def _pair_mahalanobis_sq(a: Gaussian, b: Gaussian, H: FloatArray) -> FloatArray:
    """``(Ha - Hb)^T (H Pa H^T + H Pb H^T)^-1 (Ha - Hb)`` per pair, (P,)."""
    diff = (a.mean - b.mean) @ H.T
    S = H @ (a.cov + b.cov) @ H.T
    out: FloatArray = np.einsum("pi,pi->p", diff, np.linalg.solve(S, diff[:, :, None])[:, :, 0])
    return out


def stitch_cost(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> tuple[IntArray, FloatArray]:
    """Squared Mahalanobis distance of every candidate link (end of one track, start of another).

    Parameters
    ----------
    results : TrackResults
        One sequence's rows.
    config : RefineConfig, optional
        ``stitch_max_gap``, ``stitch_min_rows`` and ``motion``.
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps (as :func:`~utrack_core.refine.smooth_tracks`): the
        filters and both predictions move with the camera, so the two meet in the pixels
        of the gap's middle frame. None or identities: the cost without camera motion.

    Returns
    -------
    ids : ndarray of int64, shape (K,)
        The tracks that take part (at least ``stitch_min_rows`` rows), ascending.
    cost : ndarray of float64, shape (K, K)
        Row = the track that ends, column = the track that starts later (within
        ``stitch_max_gap`` missing frames, same label); ``+inf`` for pairs that cannot link.
        Both are predicted to the middle frame of the gap (the earlier one forward, the
        later one backward, ``ceil(gap / 2)`` and ``floor(gap / 2)`` frames) and compared
        with both covariances, over ``cx, cy, a, h`` (chi-square, 4 degrees of freedom).
    """
    cfg = RefineConfig() if config is None else config
    ids, counts = np.unique(results.ids, return_counts=True)
    ids = ids[counts >= max(cfg.stitch_min_rows, 1)]
    cost = np.full((len(ids), len(ids)), np.inf)
    if len(ids) < 2:
        return ids, cost
    warps = as_frame_warps(camera_motion, int(results.frames.max()))
    end, start, first, last = _end_states(results, ids, cfg, warps)
    label = np.zeros(len(ids), np.int64)
    label[np.searchsorted(ids, results.ids[np.isin(results.ids, ids)])] = results.labels[
        np.isin(results.ids, ids)
    ]
    step = first[None, :] - last[:, None]  # frames from the end of i to the start of j
    cand = (step >= 1) & (step <= cfg.stitch_max_gap + 1) & (label[:, None] == label[None, :])
    i, j = np.nonzero(cand)
    if not len(i):
        return ids, cost
    ahead = (step[i, j] + 1) // 2
    fwd = None if warps is None else (warps, last[i], False)
    bwd = None if warps is None else (warps, first[j], True)
    a = _predict_steps(Gaussian(end.mean[i], end.cov[i]), ahead, cfg.motion, fwd)
    b = _predict_steps(Gaussian(start.mean[j], start.cov[j]), step[i, j] - ahead, cfg.motion,
                       bwd)
    # the backward filter runs in reversed time: flip its velocities to compare states
    flip = np.diag([1.0, 1, 1, 1, -1, -1, -1, -1])
    b = Gaussian(b.mean @ flip, flip @ b.cov @ flip)
    cost[i, j] = _pair_mahalanobis_sq(a, b, cfg.motion.H)
    return ids, cost


def stitch_tracks(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> TrackResults:
    """Give a later track the id of an earlier one it continues (one-to-one, Hungarian).

    Parameters
    ----------
    results : TrackResults
        One sequence's rows.
    config : RefineConfig, optional
        ``stitch_gate`` (chi-square quantile), ``stitch_max_gap``, ``stitch_min_rows``.
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps, as for :func:`stitch_cost`.

    Returns
    -------
    TrackResults
        The same rows in the same order; a track linked to an earlier one takes its id
        (chains follow: A -> B -> C all become A). Boxes are unchanged (gaps are filled
        by ``interpolate`` or ``smooth``).

    Notes
    -----
    Links minimise the total :func:`stitch_cost` by the Hungarian method
    (:func:`~utrack_core.matching.hungarian`), each track ending at most once and
    starting at most once, and pairs above ``stitch_gate`` are never taken.

    Examples
    --------
    >>> frames = [1, 2, 3, 4, 8, 9, 10, 11]
    >>> boxes = [[2.0 * f, 0, 2.0 * f + 20, 50] for f in frames]
    >>> r = stitch_tracks(TrackResults.from_arrays(frames, [1] * 4 + [2] * 4, boxes))
    >>> r.ids.tolist()
    [1, 1, 1, 1, 1, 1, 1, 1]
    """
    cfg = RefineConfig() if config is None else config
    ids, cost = stitch_cost(results, config=cfg, camera_motion=camera_motion)
    if not np.isfinite(cost).any():
        return results
    # "augment": leaving a track unlinked costs gate / 2, so no pair above the gate is taken
    # and the gate does not distort the optimum (solve-then-filter would)
    pairs = hungarian(cost, max_cost=cfg.stitch_gate, gating="augment").pairs
    if not len(pairs):
        return results
    before = {int(ids[b]): int(ids[a]) for a, b in pairs.tolist()}
    root = {}
    for k in before:
        r = k
        while r in before:  # links go forward in time, so this ends
            r = before[r]
        root[k] = r
    new_ids = np.array([root.get(k, k) for k in results.ids.tolist()], dtype=np.int64)
    return results.replace_columns(ids=new_ids)

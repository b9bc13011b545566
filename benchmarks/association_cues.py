"""Two published box-only association cues against the swaps of issues #27/#29, measured.

  python benchmarks/association_cues.py [--data ../shared/data] [--cache DIR]
      [--sets mot17,mot17-nocmc,mot15,mot15-indomain,pets09] [--pets-detections FILE]
      [--settings off,dcm-val,dcm-test,hmiou,hmiou-rank,hmiou-cov1,hmiou-cov1.96,tcm,hmiou+tcm]
      (each of mot17, mot15 and pets09 also prints how well each cue tells one person's
      next detection from another's: continuation_hiou)
      [--trackers LABEL,...]

Most identity switches left after camera-motion compensation are swaps between two tracks
that exist at the same time (docs/offline.md "Why motion alone cannot tell"). Two published
trackers answer that case without appearance, each from a cue that is not motion:

``dcm-val`` / ``dcm-test``  SparseTrack's *depth cascading matching* (Liu et al. 2023,
    hustvl/SparseTrack ``tracker/sparse_tracker.py``): the pseudo-depth of a box is its
    bottom edge (nearer people stand lower in the image); a round's tracks and detections
    are each cut into ``L`` equal-width depth levels between their own nearest and farthest
    member, and the levels are matched one after the other from near to far, each with
    what the nearer levels left. ``dcm-val``: the levels of SparseTrack's MOT17 half-val
    configuration (``mot17_ab_track_cfg.py``: first round 1 level, i.e. unchanged, second
    round 8); ``dcm-test``: its MOT17 test configuration (``mot17_track_cfg.py``: 3 and 3).
    SparseTrack's other values (thresholds 0.6/0.85/0.7, second-round IoU 0.7) are not
    taken: only the cascade is measured. One deviation: SparseTrack drops the levels one set
    has beyond the other set's count (only possible when a set has a single distinct depth);
    here they are matched with the leftovers, as every other level. ByteTrack only (it is a
    ByteTrack variant).
``hmiou``  Hybrid-SORT's *height-modulated IoU* (Yang et al. 2024, ymzis69/HybridSORT
    ``trackers/hybrid_sort_tracker/association.py`` ``hmiou``): every IoU association round
    uses ``IoU x HIoU``, ``HIoU`` the overlap of the two boxes' vertical extents over their
    union (:func:`height_iou`), with the rounds' own thresholds, as Hybrid-SORT's
    ``asso_func``. ByteTrack: its three rounds (first, low-score, unconfirmed); OC-SORT: its
    first round, BYTE and OCR.
``hmiou-rank``  (ours) ``IoU x HIoU`` only chooses between candidates: a pair is admitted by
    the round's plain IoU gate and the assignment minimises ``1 - IoU x HIoU`` (fused with
    the score where the round fuses it). ByteTrack only.
``hmiou-cov1`` / ``hmiou-cov1.96``  (ours) ``hmiou`` with each detection edge free to move
    by 1 / 1.96 of its standard deviation (the detection's covariance) towards the track's
    before the height overlap is taken (:func:`height_iou_within`): the cue discounted by
    the detector's own vertical uncertainty. The calibrated ByteTrack preset only (the rows
    with covariances).

``tcm``  Hybrid-SORT's *tracklet confidence modelling* on ByteTrack, as that repository's
    "TCM on other trackers" (``trackers/byte_tracker/byte_tracker_score.py``, ``matching.py``
    ``add_score_kalman``; its MOT17-val command ``run_byte.py ... --TCM_first_step
    --TCM_first_step_weight 0.6``): each track keeps a Kalman estimate of its detection
    score (state ``[score, d score]``, initial and process standard deviations 1e-2 and
    1e-5, measurement 1e-1: ``KalmanFilter_score``), predicted with the pool and updated on
    every match with the score the track held *before* the match (the reference's order);
    the first round adds ``0.6 * |clip(predicted score, high threshold, 1) - detection
    score|`` to its fused cost under the same gate. The low-score round is unchanged (the
    command leaves ``--TCM_byte_step`` off). OC-SORT: Hybrid-SORT's own confidence cue
    (:class:`TCMOCSORT`: the score in its box filter, first and BYTE rounds, weights 1).
``hmiou+tcm``  both of Hybrid-SORT's weak cues at once. OC-SORT: ``hmiou``'s IoU rounds and
    ``tcm``'s terms (:class:`HybridCuesOCSORT`), Hybrid-SORT's own pair (its robust
    four-corner direction term not included). ByteTrack: ``hmiou`` in every round and
    ``tcm``'s term in the first (:class:`HybridCuesByteTrack`), our combination (the
    repository publishes TCM alone for ByteTrack).

Nothing is tuned: each cue runs with its published values; the trackers are the presets of
benchmarks/occlusion.py. Sets: those of benchmarks/occlusion.py (``mot17`` with BoT-SORT's
GMC files, ``mot17-nocmc`` without, ``mot15`` with the MOT17 covariance model, ``pets09``
with the ``pets09-person`` detector's covariances) and ``mot15-indomain`` (MOT15 with
leave-one-sequence-out in-domain covariances, benchmarks/calibrated_variant.py; its baseline
rows are those of ``mot15``). The cues live in this script as subclasses of the trackers
(they were measured before any of them entered the library: docs/occlusion.md "Association
cues"). No randomness.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import occlusion as occ
from _bench import save_run, table

from utrack_core.config import ByteTrackConfig
from utrack_core.eval import paired_bootstrap
from utrack_core.io.runner import build_tracker
from utrack_core.trackers import ocsort as ocsort_module
from utrack_core.trackers._np_track import mean_to_xyxy
from utrack_core.trackers.bytetrack import ByteTrack
from utrack_core.trackers.ocsort import OCSORT

#: Depth levels (first round, second round) of SparseTrack's two MOT17 configurations.
DCM_LEVELS = {"dcm-val": (1, 8), "dcm-test": (3, 3)}
#: Standard deviations each detection edge may move before the height overlap (ours).
EDGE_SIGMAS = {"hmiou-cov1": 1.0, "hmiou-cov1.96": 1.96}
#: Hybrid-SORT's first-step TCM weight for ByteTrack on MOT17 val (its README command).
TCM_WEIGHT = 0.6
SETTINGS = ["off", *DCM_LEVELS, "hmiou", "hmiou-rank", *EDGE_SIGMAS, "tcm", "hmiou+tcm"]
BYTETRACK_ONLY = {*DCM_LEVELS, "hmiou-rank", *EDGE_SIGMAS}
COVARIANCE_ONLY = set(EDGE_SIGMAS)


def _vertical_iou(top_a, bottom_a, top_b, bottom_b):  # type: ignore[no-untyped-def]
    """Overlap over union of the extents ``[top, bottom]`` (broadcast), 0 if disjoint."""
    overlap = np.minimum(bottom_a, bottom_b) - np.maximum(top_a, top_b)
    span = np.maximum(bottom_a, bottom_b) - np.minimum(top_a, top_b)
    return np.clip(overlap, 0.0, None) / np.maximum(span, 1e-12)


def height_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, D) overlap of the vertical extents of xyxy boxes `a` (T, 4) and `b` (D, 4).

    ``(min(y2) - max(y1)) / (max(y2) - min(y1))``, 0 where they do not overlap (Hybrid-SORT
    lets it go negative, but multiplies it by an IoU that is then 0: the product is equal).
    """
    return _vertical_iou(a[:, None, 1], a[:, None, 3], b[None, :, 1], b[None, :, 3])


def height_iou_within(a: np.ndarray, b: np.ndarray, cov: np.ndarray, k: float) -> np.ndarray:
    """:func:`height_iou` with each edge of `b` free to move within ``k`` standard deviations.

    `cov` (D, 4, 4) the xyxy covariances of `b`: its top and bottom edges move towards
    `a`'s by at most ``k * sqrt(cov[:, 1, 1])`` and ``k * sqrt(cov[:, 3, 3])`` px (the most
    level placement the detector's own uncertainty allows) before the overlap is taken.
    """
    reach_top, reach_bottom = k * np.sqrt(cov[:, 1, 1]), k * np.sqrt(cov[:, 3, 3])
    top_b = np.clip(a[:, None, 1], b[None, :, 1] - reach_top, b[None, :, 1] + reach_top)
    bottom_b = np.clip(a[:, None, 3], b[None, :, 3] - reach_bottom, b[None, :, 3] + reach_bottom)
    return _vertical_iou(a[:, None, 1], a[:, None, 3], top_b, bottom_b)


def depth_levels(bottom: np.ndarray, levels: int) -> np.ndarray:
    """SparseTrack's level of each box (0 = nearest) from its bottom edge `bottom` (N,), px.

    Pseudo-depth ``-y2``; ``levels`` bins of width ``(max - min + 1) / levels`` from the
    nearest box, as ``SparseTracker.get_deep_range``.
    """
    depth = -np.asarray(bottom, dtype=float)
    if levels <= 1 or len(depth) == 0 or depth.max() == depth.min():
        return np.zeros(len(depth), dtype=np.int64)
    step = (depth.max() - depth.min() + 1.0) / levels
    return np.minimum(((depth - depth.min()) // step).astype(np.int64), levels - 1)


class DepthCascadeByteTrack(ByteTrack):
    """ByteTrack whose first and second rounds are SparseTrack's depth cascades."""

    def __init__(self, config: Any, levels: tuple[int, int]) -> None:
        super().__init__(config)
        self._levels = levels

    def _round(self, rel, rows, cols, dets, *, fuse, max_cost, mahalanobis=True):  # type: ignore[no-untyped-def]
        # The first round fuses the score, the second does not; the unconfirmed round
        # (no Mahalanobis gate) is left as it is.
        n = self._levels[0] if fuse else self._levels[1]
        if not mahalanobis or n <= 1 or len(rows) == 0 or len(cols) == 0:
            return super()._round(rel, rows, cols, dets, fuse=fuse, max_cost=max_cost,
                                  mahalanobis=mahalanobis)
        t_level = depth_levels(mean_to_xyxy(self._store.mean.take(rows, 0))[:, 3], n)
        d_level = depth_levels(dets.boxes[cols, 3], n)
        left_r = left_c = np.zeros(0, dtype=np.int64)
        found = []
        for level in range(n):
            lr = np.sort(np.concatenate([left_r, np.flatnonzero(t_level == level)]))
            lc = np.sort(np.concatenate([left_c, np.flatnonzero(d_level == level)]))
            if len(lr) and len(lc):
                p = super()._round(rel, rows[lr], cols[lc], dets, fuse=fuse,
                                   max_cost=max_cost, mahalanobis=mahalanobis)
                found.append(np.column_stack([lr[p[:, 0]], lc[p[:, 1]]]))
                lr, lc = np.delete(lr, p[:, 0]), np.delete(lc, p[:, 1])
            left_r, left_c = lr, lc
        if not found:
            return np.zeros((0, 2), dtype=np.int64)
        pairs = np.concatenate(found).astype(np.int64)
        return pairs[np.argsort(pairs[:, 0], kind="stable")]  # by row, as _round's callers need


class HMIoUByteTrack(ByteTrack):
    """ByteTrack whose rounds use Hybrid-SORT's ``IoU x HIoU`` (``rank``: only to choose)."""

    def __init__(self, config: Any, rank_only: bool = False, edge_sigmas: float = 0.0) -> None:
        super().__init__(config)
        self._rank_only = rank_only
        self._edge_sigmas = edge_sigmas  # > 0: height_iou_within the detections' covariance

    def _round(self, rel, rows, cols, dets, *, fuse, max_cost, mahalanobis=True):  # type: ignore[no-untyped-def]
        if len(rows) == 0 or len(cols) == 0:
            return np.zeros((0, 2), dtype=np.int64)
        from utrack_core.matching import _Pairs, _round_cost, _solve_augment

        tracks = mean_to_xyxy(self._store.mean)
        if self._edge_sigmas > 0:
            if dets.covariances is None:
                raise ValueError("hmiou-cov settings need detections with covariances")
            hiou = height_iou_within(tracks, dets.boxes, dets.covariances, self._edge_sigmas)
        else:
            hiou = height_iou(tracks, dets.boxes)
        if isinstance(rel, _Pairs):
            if not self._rank_only:
                rel = _Pairs(rel.rows, rel.cols, rel.iou * hiou[rel.rows, rel.cols])
                return super()._round(rel, rows, cols, dets, fuse=fuse, max_cost=max_cost,
                                      mahalanobis=mahalanobis)
            dense = np.zeros(hiou.shape)
            dense[rel.rows, rel.cols] = rel.iou
            rel = dense
        if not self._rank_only:
            return super()._round(rel * hiou, rows, cols, dets, fuse=fuse, max_cost=max_cost,
                                  mahalanobis=mahalanobis)
        if self.config.class_aware or self.config.uncertainty.mahalanobis_gate is not None:
            raise NotImplementedError("hmiou-rank: the presets measured have neither option")
        fused = dets.scores[cols] if (fuse and self.config.fuse_score) else None
        admitted = _round_cost(rel, rows, cols, fused) < max_cost
        cost = np.where(admitted, _round_cost(rel * hiou, rows, cols, fused), np.inf)
        # Every admitted pair has IoU x HIoU > 0, so cost < 1: a limit of 1 keeps them all.
        return _solve_augment(cost, 1.0, self._solver)


class ScoreKalman:
    """A constant-velocity Kalman filter of each track's detection score, ``[score, d score]``.

    Variances: `p0` initial and `q` process (score, rate), `r` measurement. The defaults
    are Hybrid-SORT's ByteTrack ``KalmanFilter_score`` (standard deviations 1e-2 / 1e-5
    initial and process, 1e-1 measurement): in effect a slow exponential smoothing of the
    scores (steady gain about 0.095). Indexed by track id.
    """

    def __init__(self, q: tuple[float, float] = (1e-4, 1e-10), r: float = 1e-2,
                 p0: tuple[float, float] = (1e-4, 1e-10)) -> None:
        self.Q, self.R, self.P0 = np.diag(q), r, np.diag(p0)
        self.mean = np.zeros((0, 2))
        self.cov = np.zeros((0, 2, 2))

    def grow(self, n: int) -> None:
        """Room for track ids below `n`."""
        if n > len(self.mean):
            extra = n - len(self.mean) + 64
            self.mean = np.concatenate([self.mean, np.zeros((extra, 2))])
            self.cov = np.concatenate([self.cov, np.zeros((extra, 2, 2))])

    def initiate(self, ids: np.ndarray, scores: np.ndarray) -> None:
        self.mean[ids] = np.column_stack([scores, np.zeros(len(ids))])
        self.cov[ids] = self.P0

    def predict(self, ids: np.ndarray, steps: int = 1) -> None:
        F = np.array([[1.0, 1.0], [0.0, 1.0]])
        for _ in range(steps):
            self.mean[ids] = self.mean[ids] @ F.T
            self.cov[ids] = F @ self.cov[ids] @ F.T + self.Q

    def update(self, ids: np.ndarray, z: np.ndarray) -> None:
        P = self.cov[ids]
        S = P[:, 0, 0] + self.R
        K = P[:, :, 0] / S[:, None]  # (n, 2)
        self.mean[ids] += K * (z - self.mean[ids, 0])[:, None]
        self.cov[ids] = P - K[:, :, None] * K[:, None, :] * S[:, None, None]


class TCMByteTrack(ByteTrack):
    """ByteTrack whose first round adds Hybrid-SORT's track-confidence term to its cost."""

    def __init__(self, config: Any, weight: float = TCM_WEIGHT) -> None:
        super().__init__(config)
        self._weight = weight
        self._scores = ScoreKalman()

    def reset(self) -> None:
        super().reset()
        self._scores = ScoreKalman()

    def update(self, detections, *, frame_gap=1, camera_motion=None):  # type: ignore[no-untyped-def]
        s = self._store
        first_new = self._next_id
        # The reference predicts the pool: confirmed tracked and lost tracks.
        self._scores.predict(s.id[s.activated], int(frame_gap))
        before = np.zeros(first_new)  # by id: the score each track held before this frame
        before[s.id] = s.score
        out = super().update(detections, frame_gap=frame_gap, camera_motion=camera_motion)
        if len(detections):
            s = self._store
            self._scores.grow(self._next_id)
            born = s.id >= first_new
            self._scores.initiate(s.id[born], s.score[born])
            ids = s.id[(s.det_index >= 0) & ~born]
            # Updated with the score the track held before this match (the reference's order).
            self._scores.update(ids, before[ids])
        return out

    def _round(self, rel, rows, cols, dets, *, fuse, max_cost, mahalanobis=True):  # type: ignore[no-untyped-def]
        first = fuse and mahalanobis  # the unconfirmed round fuses too, but has no gate
        if not first or self._weight == 0 or len(rows) == 0 or len(cols) == 0:
            return super()._round(rel, rows, cols, dets, fuse=fuse, max_cost=max_cost,
                                  mahalanobis=mahalanobis)
        from utrack_core.matching import _Pairs, _round_cost, _solve_augment

        if self.config.class_aware or self.config.uncertainty.mahalanobis_gate is not None:
            raise NotImplementedError("tcm: the presets measured have neither option")
        if isinstance(rel, _Pairs):
            dense = np.zeros((len(self._store), len(dets)))
            dense[rel.rows, rel.cols] = rel.iou
            rel = dense
        fused = dets.scores[cols] if self.config.fuse_score else None
        cost = _round_cost(self._first_round_overlap(rel, dets), rows, cols, fused)
        pred = np.clip(self._scores.mean[self._store.id[rows], 0],
                       self.config.high_score_threshold, 1.0)
        cost += self._weight * np.abs(pred[:, None] - dets.scores[cols][None, :])
        return _solve_augment(cost, max_cost, self._solver)

    def _first_round_overlap(self, iou: np.ndarray, dets: Any) -> np.ndarray:
        """The first round's (T_all, D_all) overlap before the score terms: the IoU."""
        return iou


class HybridCuesByteTrack(TCMByteTrack, HMIoUByteTrack):
    """ByteTrack with both of Hybrid-SORT's weak cues: ``IoU x HIoU`` in every round and
    the confidence term in the first (``hmiou+tcm``)."""

    def _first_round_overlap(self, iou: np.ndarray, dets: Any) -> np.ndarray:
        return iou * height_iou(mean_to_xyxy(self._store.mean), dets.boxes)


class TCMOCSORT(OCSORT):
    """OC-SORT with Hybrid-SORT's tracklet confidence modelling in its first and BYTE rounds.

    Hybrid-SORT (an OC-SORT) keeps the score in its box filter's state (``[.., c, ..,
    dc]``: initial variances 10 and 1e4, process 1 and 1e-4, measurement 10,
    ``hybrid_sort.py``); the first round subtracts ``w1 * |clip(predicted c, det
    threshold, 1) - detection score|`` from its IoU + direction score (the IoU gate and the
    one-to-one shortcut unchanged), the BYTE round subtracts ``w2 * |clip(2 c_t - c_{t-1},
    0.1, det threshold) - score|`` from the IoU (``c_{t-1}`` only when the track was also
    matched the frame before, else ``c_t``) and gates on the result; ``w1 = w2 = 1``
    (``yolox_x_ablation_hybrid_sort.py``; OC-SORT's MOT17 presets run without BYTE, so
    there only the first round's term acts). One deviation: the score is not replayed by
    OC-SORT's re-update (ORU) after a gap, only predicted through it.
    """

    def __init__(self, config: Any, weights: tuple[float, float] = (1.0, 1.0)) -> None:
        super().__init__(config)
        self._weights = weights
        self._scores = ScoreKalman(q=(1.0, 1e-4), r=10.0, p0=(10.0, 1e4))
        self._conf = np.zeros(0)  # by id: last matched score, and the one before (NaN: none)
        self._pre = np.zeros(0)
        self._first = self._byte = np.zeros(0)  # this frame's predicted score per store row
        k, first = self._k, self._k.first_round_cost

        def first_round_cost(prev, hits, has_v, vel, det_boxes, det_scores, trk_boxes, inertia):  # type: ignore[no-untyped-def]
            cost, iou = first(prev, hits, has_v, vel, det_boxes, det_scores, trk_boxes, inertia)
            pred = self._first
            if len(pred) != len(trk_boxes) and len(pred) == len(self._store):
                pred = pred[~ocsort_module._last_stage_only(self._store)]  # not in round 1
            if len(pred) != len(trk_boxes):
                raise RuntimeError("tcm: a track was dropped before the first round")
            dif = np.abs(det_scores[:, None] - pred[None, :])
            return cost - self._weights[0] * dif, iou

        self._k = dataclasses.replace(k, first_round_cost=first_round_cost)

    def update(self, detections, *, frame_gap=1, camera_motion=None):  # type: ignore[no-untyped-def]
        cfg, s = self.config, self._store
        first_new = self._next_id
        self._scores.predict(s.id, int(frame_gap))  # every track is predicted
        self._first = np.clip(self._scores.mean[s.id, 0], cfg.det_threshold, 1.0)
        conf, pre = self._conf[s.id], self._pre[s.id]
        self._byte = np.clip(np.where(np.isnan(pre), conf, 2.0 * conf - pre),
                             cfg.low_score_threshold, cfg.det_threshold)
        out = super().update(detections, frame_gap=frame_gap, camera_motion=camera_motion)
        s = self._store
        n = self._next_id + 64
        if n > len(self._conf):
            self._scores.grow(n)
            self._conf = np.concatenate([self._conf, np.zeros(n - len(self._conf))])
            self._pre = np.concatenate([self._pre, np.full(n - len(self._pre), np.nan)])
        hit = s.det_index >= 0
        born = s.id >= first_new
        score = detections.scores[np.where(hit, s.det_index, 0)] if len(detections) else None
        if score is not None:
            self._scores.initiate(s.id[born], score[born])
            self._conf[s.id[born]] = score[born]
            self._pre[s.id[born]] = np.nan
            again = hit & ~born
            self._scores.update(s.id[again], score[again])
            self._pre[s.id[again]] = self._conf[s.id[again]]
            self._conf[s.id[again]] = score[again]
        self._pre[s.id[~hit]] = np.nan
        return out

    def _iou_rematch(self, left_boxes, trk_boxes, s, dets, det_idx, trk_rows):  # type: ignore[no-untyped-def]
        byte_round = len(det_idx) and dets.scores[det_idx].max() < self.config.det_threshold
        if not byte_round or self._weights[1] == 0:
            return super()._iou_rematch(left_boxes, trk_boxes, s, dets, det_idx, trk_rows)
        if self.config.class_aware or self.config.uncertainty.mahalanobis_gate is not None:
            raise NotImplementedError("tcm: the presets measured have neither option")
        from utrack_core.matching import _solve_full as solve_full

        thr = self.config.iou_threshold
        iou_m = self._k.iou_dense(left_boxes, trk_boxes, 0.0)
        if iou_m.size == 0 or not iou_m.max() > thr:
            return np.zeros((0, 2), dtype=np.int64), False
        iou_m = iou_m - self._weights[1] * np.abs(
            dets.scores[det_idx][:, None] - self._byte[trk_rows][None, :])
        pairs = solve_full(-iou_m, self._solver)
        return pairs[iou_m[pairs[:, 0], pairs[:, 1]] >= thr], True


class HMIoUOCSORT(OCSORT):
    """OC-SORT whose IoU rounds (first, BYTE, OCR) use ``IoU x HIoU``."""

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        self._k = _with_height_iou(self._k)


class HybridCuesOCSORT(TCMOCSORT):
    """OC-SORT with both of Hybrid-SORT's weak cues (``hmiou+tcm``): ``IoU x HIoU`` in its
    IoU rounds (:class:`HMIoUOCSORT`) and the confidence terms (:class:`TCMOCSORT`)."""

    def __init__(self, config: Any) -> None:
        super().__init__(config)
        self._k = _with_height_iou(self._k)


def _with_height_iou(k: Any) -> Any:
    """OC-SORT kernels `k` whose dense IoU and first-round IoU carry the height factor."""
    dense, first = k.iou_dense, k.first_round_cost

    def iou_dense(a, b, offset):  # type: ignore[no-untyped-def]
        return dense(a, b, offset) * height_iou(a, b)

    def first_round_cost(prev, hits, has_v, vel, det_boxes, det_scores, trk_boxes, inertia):  # type: ignore[no-untyped-def]
        cost, iou = first(prev, hits, has_v, vel, det_boxes, det_scores, trk_boxes, inertia)
        return cost, iou * height_iou(det_boxes, trk_boxes)

    return dataclasses.replace(k, iou_dense=iou_dense, first_round_cost=first_round_cost)


@contextlib.contextmanager
def _hmiou_pairs() -> Iterator[None]:
    """OC-SORT's sparse IoU (large frames) with the height factor, while the context lasts."""
    plain = ocsort_module.iou_pairs

    def pairs(a, b, offset):  # type: ignore[no-untyped-def]
        rel = plain(a, b, offset)
        ar, bc = a[rel.rows], b[rel.cols]
        return type(rel)(rel.rows, rel.cols,
                         rel.iou * _vertical_iou(ar[:, 1], ar[:, 3], bc[:, 1], bc[:, 3]))

    with mock.patch.object(ocsort_module, "iou_pairs", pairs):
        yield


def maker(setting: str) -> tuple[Callable[[Any], Any], contextlib.AbstractContextManager[Any]]:
    """(tracker factory, context to run it in) of one setting."""
    def make(cfg: Any) -> Any:
        bytetrack = isinstance(cfg, ByteTrackConfig)
        if setting == "off":
            return build_tracker(cfg)
        if setting in DCM_LEVELS and bytetrack:
            return DepthCascadeByteTrack(cfg, DCM_LEVELS[setting])
        if setting in ("hmiou", "hmiou-rank") and bytetrack:
            return HMIoUByteTrack(cfg, rank_only=setting == "hmiou-rank")
        if setting in EDGE_SIGMAS and bytetrack:
            return HMIoUByteTrack(cfg, rank_only=False, edge_sigmas=EDGE_SIGMAS[setting])
        if setting == "tcm":
            return TCMByteTrack(cfg) if bytetrack else TCMOCSORT(cfg)
        if setting == "hmiou+tcm":
            return HybridCuesByteTrack(cfg) if bytetrack else HybridCuesOCSORT(cfg)
        if setting == "hmiou":
            return HMIoUOCSORT(cfg)
        raise ValueError(f"setting {setting!r} is ByteTrack only")
    return make, (_hmiou_pairs() if setting in ("hmiou", "hmiou+tcm")
                  else contextlib.nullcontext())


def continuation_hiou(ds: dict[str, Any], min_score: float = 0.6) -> dict[str, float]:
    """How level a true continuation is: HIoU of one person's detections in frames f, f + 1.

    Each ground-truth target (``ignore`` rows and, in MOT17, classes other than pedestrian
    left out) takes the high-score detection (``score > min_score``, ByteTrack's first
    round) of best IoU >= 0.5 with it; over the targets matched in two consecutive frames,
    the HIoU and IoU of their two detections (HMIoU assumes HIoU near 1 for them), and the
    absolute change of their scores (TCM assumes it small). *Confusers*: another target's
    detection in frame f + 1 that overlaps the person's frame-f detection at IoU > 0.3 (a
    candidate an IoU round could hand the person's track); ``*_right`` is the share of
    such (continuation, confuser) pairs in which the cue prefers the continuation
    (continuation's HIoU larger, its score change smaller; ties count half).
    """
    from utrack_core.boxes import box_iou
    from utrack_core.io import read_detections, read_mot_ground_truth

    hious, ious, dscore = [], [], []
    hiou_right: list[float] = []
    score_right: list[float] = []
    for seq in ds["names"]:
        frames = dict(read_detections(ds["plain"] / f"{seq}.txt"))
        matched: dict[tuple[int, int], tuple[np.ndarray, float]] = {}
        for f, ann in read_mot_ground_truth(ds["gt"] / seq / "gt" / "gt.txt"):
            det = frames.get(f)
            keep = ~ann.ignore & ((ann.labels == 1) | (ann.labels == -1))
            if det is None or not keep.any():
                continue
            high = det.scores > min_score
            boxes, scores = det.boxes[high], det.scores[high]
            if len(boxes) == 0:
                continue
            overlap = box_iou(ann.boxes[keep], boxes)
            best = overlap.argmax(1)
            for pid, j, o in zip(ann.ids[keep], best, overlap.max(1), strict=True):
                if o >= 0.5:
                    matched[(int(pid), f)] = (boxes[j], float(scores[j]))
        by_frame: dict[int, list[tuple[int, np.ndarray, float]]] = {}
        for (pid, f), (box, score) in matched.items():
            by_frame.setdefault(f, []).append((pid, box, score))
        for (pid, f), (box, score) in matched.items():
            nxt = matched.get((pid, f + 1))
            if nxt is None:
                continue
            h_true = height_iou(box[None], nxt[0][None])[0, 0]
            hious.append(h_true)
            ious.append(box_iou(box[None], nxt[0][None])[0, 0])
            dscore.append(abs(nxt[1] - score))
            for q, qbox, qscore in by_frame.get(f + 1, []):
                if q != pid and box_iou(box[None], qbox[None])[0, 0] > 0.3:
                    h_q = height_iou(box[None], qbox[None])[0, 0]
                    hiou_right.append(0.5 if h_q == h_true else float(h_true > h_q))
                    d_q = abs(qscore - score)
                    score_right.append(0.5 if d_q == dscore[-1] else float(dscore[-1] < d_q))
    h, i, d = np.array(hious), np.array(ious), np.array(dscore)
    return {"pairs": float(len(h)), "hiou_median": float(np.median(h)),
            "hiou_p10": float(np.percentile(h, 10)), "iou_median": float(np.median(i)),
            "hmiou_below_0.2": float(np.mean(h * i < 0.2)), "iou_below_0.2": float(np.mean(i < 0.2)),
            "score_change_median": float(np.median(d)), "score_change_p90": float(np.percentile(d, 90)),
            "confusers": float(len(score_right)),
            "hiou_right": float(np.mean(hiou_right)) if hiou_right else float("nan"),
            "score_right": float(np.mean(score_right)) if score_right else float("nan")}


def main(argv: list[str] | None = None) -> int:
    args = occ.parser(__doc__ or "", "benchmarks/results/association_cues",
                      "mot17,mot17-nocmc,mot15,mot15-indomain,pets09", SETTINGS).parse_args(argv)
    mistake = occ.bad_arguments(args, SETTINGS)
    if mistake:
        print(mistake, file=sys.stderr)
        return 2
    sets, settings = args.sets.split(","), args.settings.split(",")
    env, start = occ.begin("association_cues.py", argv, args)
    records = []
    with tempfile.TemporaryDirectory() as tmp_s:
        cache = args.cache or Path(tmp_s)
        for name in sets:
            ds = occ.DATA_SETS[name](args, cache)
            if name in ("mot17", "mot15", "pets09"):
                cont = continuation_hiou(ds)
                records.append({"set": name, "continuation": cont})
                print(f"  {name}: consecutive detections of one person: " + ", ".join(
                    f"{k} {v:.0f}" if k in ("pairs", "confusers") else f"{k} {v:.3f}"
                    for k, v in cont.items()), flush=True)
            for label, cfg, cov in occ._trackers():
                if args.trackers != "all" and label not in args.trackers.split(","):
                    continue
                if name == "mot15-indomain" and not cov:
                    continue  # no covariances: the baseline rows of mot15
                for setting in settings:
                    if setting in BYTETRACK_ONLY and "ByteTrack" not in label:
                        continue
                    if setting in COVARIANCE_ONLY and not cov:
                        continue
                    make, context = maker(setting)
                    with context:
                        rec = {"set": name, "tracker": label, "setting": setting,
                               **occ._run_row(cfg, ds["cov"] if cov else ds["plain"], ds,
                                              name.startswith("mot17"), make=make)}
                    ev = rec.pop("evaluation")
                    if setting == "off":
                        off_ev = ev
                    elif len(ds["names"]) > 1 and "off" in settings:
                        # Which of the differences 7 (MOT17) or 11 (MOT15) sequences resolve.
                        rec["bootstrap"] = {
                            m: {"difference": d.difference, "ci": [d.ci_low, d.ci_high],
                                "prob_better": d.prob_better}
                            for m, d in paired_bootstrap(ev, off_ev, metrics=("HOTA", "IDF1"),
                                                         seed=0).items()}
                    records.append(rec)
                    boot = "".join(
                        f" | {m} {b['difference']:+.2f} [{b['ci'][0]:+.2f}, {b['ci'][1]:+.2f}]"
                        f" better in {b['prob_better']:.0%}"
                        for m, b in rec.get("bootstrap", {}).items())
                    print(f"  {name:14s} {label:26s} {setting:10s} " + " ".join(
                        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                        for k in occ.COLUMNS) + boot, flush=True)
    header = ["set", "tracker", "setting", *occ.COLUMNS]
    print(table(header, [[r["set"], r["tracker"], r["setting"], *[r[k] for k in occ.COLUMNS]]
                         for r in records if "tracker" in r]))
    save_run(args.output / "association_cues.json", env, start, dcm_levels=DCM_LEVELS,
             rows=records)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

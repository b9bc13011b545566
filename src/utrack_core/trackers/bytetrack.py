"""ByteTrack (Zhang et al., ECCV 2022) with the UncertaintyTrack extensions.

Association schedule and life cycle follow ifzhang/ByteTrack
``yolox/tracker/byte_tracker.py`` and ``matching.py`` (MIT, (c) 2021 Yifu Zhang) at
commit d1bf019. Changes: explicit frozen config, all tracks held as arrays and updated in
batches, per-detection measurement noise, optional class-aware association and frame
gaps, the extensions of SPEC section 6. With ``UncertaintyConfig()`` (all off) the output
equals the reference frame by frame (``tests/trackers/test_bytetrack_parity.py``).

Reference details reproduced on purpose: strict score thresholds (a score equal to a
threshold is in neither set), ``cython_bbox``'s ``+1`` IoU, ``lap.lapjv(cost_limit=...)``
gating, unconfirmed tracks are *not* predicted before their association, lost tracks
have their height velocity zeroed before prediction, and duplicate removal between the
tracked and lost lists.
"""

from __future__ import annotations

import numpy as np

from .._typing import FloatArray, IntArray
from ..boxes import _iou_trusted, _jac_to_xyxy
from ..config import ByteTrackConfig
from ..costs import fuse_score
from ..detections import Detections
from ..kalman import Gaussian, XYAHMotionModel, detection_measurement_noise, mahalanobis_sq, project
from ..matching import hungarian
from ..tracks import Tracks
from ._common import (
    check_frame,
    class_gate,
    ellipse_keep,
    positive_size,
    relaxation_match,
)
from ._store import TrackStore

__all__ = ["ByteTrack"]

_SPEC = {
    "id": ((), np.int64),
    "mean": ((8,), np.float64),
    "cov": ((8, 8), np.float64),
    "activated": ((), np.bool_),
    "score": ((), np.float64),
    "label": ((), np.int64),
    "start_frame": ((), np.int64),
    "end_frame": ((), np.int64),
    "obs_box": ((4,), np.float64),
    "obs_cov": ((4, 4), np.float64),
    "det_index": ((), np.int64),
}


def _mean_to_xyxy(mean: FloatArray) -> FloatArray:
    """``STrack.tlbr`` of the reference: x1 = cx - a h / 2, x2 = x1 + a h (same rounding)."""
    w = mean[:, 2] * mean[:, 3]
    h = mean[:, 3]
    x1 = mean[:, 0] - w / 2
    y1 = mean[:, 1] - h / 2
    return np.stack([x1, y1, w + x1, h + y1], axis=1)


def _det_ref_boxes(boxes: FloatArray) -> FloatArray:
    """Return detection boxes after the reference's tlbr -> tlwh -> tlbr round trip."""
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    return np.stack([boxes[:, 0], boxes[:, 1], w + boxes[:, 0], h + boxes[:, 1]], axis=1)


def _det_xyah(boxes: FloatArray) -> FloatArray:
    """``tlwh_to_xyah`` of the reference: cx = x1 + w / 2, a = w / h."""
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    return np.stack([boxes[:, 0] + w / 2, boxes[:, 1] + h / 2, w / h, h], axis=1)


class ByteTrack:
    """ByteTrack multi-object tracker (optionally with the UncertaintyTrack extensions).

    Parameters
    ----------
    config : ByteTrackConfig, optional
        Hyperparameters; defaults are the official ones. Use
        :func:`utrack_core.presets.uncertaintytrack` for the paper's UncertaintyTrack.

    Notes
    -----
    Call :meth:`update` once per frame, empty frames included. Detections of zero width
    or height are ignored (the ``[cx, cy, a, h]`` motion model cannot represent them).

    Examples
    --------
    >>> tracker = ByteTrack()
    >>> dets = Detections(boxes=[[10., 10., 50., 90.]], scores=[0.9])
    >>> tracker.update(dets).ids.tolist()
    [1]
    >>> tracker.update(Detections(boxes=[[12., 10., 52., 90.]], scores=[0.9])).ids.tolist()
    [1]
    """

    def __init__(self, config: ByteTrackConfig | None = None) -> None:
        self.config = ByteTrackConfig() if config is None else config
        if not isinstance(self.config, ByteTrackConfig):
            raise TypeError(f"config must be a ByteTrackConfig, got {type(self.config).__name__}")
        self.motion = XYAHMotionModel()
        self.reset()

    def reset(self) -> None:
        """Forget every track and restart ids at 1 and the frame counter at 0."""
        self._store = TrackStore.empty_like(_SPEC)
        self._n_tracked = 0  # rows [0, n_tracked) are the tracked list, the rest the lost list
        self._next_id = 1
        self.frame_id = 0

    @property
    def num_tracks(self) -> int:
        """Live tracks (tracked, unconfirmed and lost)."""
        return len(self._store)

    # ------------------------------------------------------------------ helpers
    def _measurement_noise(
        self, prior_mean: FloatArray, dets: Detections, det_idx: IntArray
    ) -> FloatArray:
        R = self.motion.fixed_measurement_noise(prior_mean)
        mode = self.config.uncertainty.measurement_noise
        if mode != "fixed" and dets.covariances is not None and len(det_idx):
            R = detection_measurement_noise(
                dets.boxes[det_idx], dets.covariances[det_idx], fmt="cxcyah", mode=mode
            )
        return R

    def _cost(
        self,
        track_boxes: FloatArray,
        track_labels: IntArray,
        det_boxes: FloatArray,
        det_scores: FloatArray,
        det_labels: IntArray,
        *,
        fuse: bool,
    ) -> FloatArray:
        cfg = self.config
        cost = 1.0 - _iou_trusted(track_boxes, det_boxes, cfg.iou_pixel_offset)
        if fuse and cfg.fuse_score and cost.size:
            cost = fuse_score(cost, det_scores)
        if cfg.class_aware:
            cost = class_gate(cost, track_labels, det_labels)
        return cost

    def _mahalanobis_gate(
        self,
        cost: FloatArray,
        mean: FloatArray,
        cov: FloatArray,
        dets: Detections,
        det_idx: IntArray,
    ) -> FloatArray:
        gate = self.config.uncertainty.mahalanobis_gate
        if gate is None or cost.size == 0:
            return cost
        H = self.motion.H
        proj = project(Gaussian(mean, cov), H)
        z = _det_xyah(dets.boxes[det_idx])
        R = self._measurement_noise_matrix(mean, dets, det_idx)
        d2 = mahalanobis_sq(proj, z, R)
        return np.where(d2 <= gate, cost, np.inf)

    def _measurement_noise_matrix(
        self, mean: FloatArray, dets: Detections, det_idx: IntArray
    ) -> FloatArray:
        """Per-detection R (D, 4, 4) for gating: detector covariance if any, else fixed."""
        if dets.covariances is not None and self.config.uncertainty.measurement_noise != "fixed":
            return detection_measurement_noise(
                dets.boxes[det_idx],
                dets.covariances[det_idx],
                fmt="cxcyah",
                mode=self.config.uncertainty.measurement_noise,
            )
        if dets.covariances is not None:
            return detection_measurement_noise(dets.boxes[det_idx], dets.covariances[det_idx])
        # Fixed noise depends on the track's height; use each detection's own height instead.
        z = _det_xyah(dets.boxes[det_idx])
        fake = np.zeros((len(det_idx), 8))
        fake[:, :4] = z
        return self.motion.fixed_measurement_noise(fake)

    # ------------------------------------------------------------------ main entry
    def update(self, detections: Detections, *, frame_gap: int = 1) -> Tracks:
        """Advance one frame.

        Parameters
        ----------
        detections : Detections
            This frame's detections (N may be 0). Boxes xyxy pixels, scores in [0, 1];
            covariances are used by the uncertainty extensions when present.
        frame_gap : int, keyword-only
            Frames elapsed since the previous call (> 1 when frames were skipped): the
            tracks are predicted that many steps and the lost-track clock advances by it.

        Returns
        -------
        Tracks
            The confirmed tracks updated this frame, in the reference's list order.
        """
        dets = check_frame(detections, frame_gap)
        cfg = self.config
        unc = cfg.uncertainty
        self.frame_id += int(frame_gap)
        frame_id = self.frame_id
        store = self._store
        n_old = len(store)
        T_tr = self._n_tracked

        boxes, scores, labels = dets.boxes, dets.scores, dets.labels
        valid = positive_size(boxes)
        high_idx = np.flatnonzero(valid & (scores > cfg.high_score_threshold))
        low_idx = np.flatnonzero(
            valid & (scores > cfg.low_score_threshold) & (scores < cfg.high_score_threshold)
        )
        low_idx = ellipse_keep(dets, low_idx, unc.tau1, unc)
        if n_old == 0:
            high_idx = ellipse_keep(dets, high_idx, unc.tau1, unc)
        ref_boxes = _det_ref_boxes(boxes)

        mean = store.mean.copy()
        cov = store.cov.copy()
        activated = store.activated
        confirmed = np.flatnonzero(activated[:T_tr])
        unconfirmed = np.flatnonzero(~activated[:T_tr])
        pool = np.concatenate([confirmed, np.arange(T_tr, n_old)]).astype(np.int64)

        # Step 2: predict the pool (tracked + lost), lost tracks with zero height velocity.
        if len(pool):
            pm = mean[pool]
            pm[pool >= T_tr, 7] = 0.0
            pred = self.motion.predict(Gaussian(pm, cov[pool]), dt=float(frame_gap))
            mean[pool] = pred.mean
            cov[pool] = pred.cov
        track_boxes = _mean_to_xyxy(mean) if n_old else np.zeros((0, 4))

        # First association: high detections vs the pool.
        c1 = self._cost(
            track_boxes[pool],
            store.label[pool],
            ref_boxes[high_idx],
            scores[high_idx],
            labels[high_idx],
            fuse=True,
        )
        c1 = self._mahalanobis_gate(c1, mean[pool], cov[pool], dets, high_idx)
        m1 = hungarian(c1, max_cost=cfg.first_round_max_cost, gating="augment", solver=cfg.solver)
        upd_rows = [pool[m1.pairs[:, 0]]]
        upd_dets = [high_idx[m1.pairs[:, 1]]]
        u_pool = pool[m1.unmatched_rows]
        rem_high = high_idx[m1.unmatched_cols]

        # Second association: low detections vs the remaining *tracked* tracks.
        r_tracked = u_pool[u_pool < T_tr]
        c2 = self._cost(
            track_boxes[r_tracked],
            store.label[r_tracked],
            ref_boxes[low_idx],
            scores[low_idx],
            labels[low_idx],
            fuse=False,
        )
        c2 = self._mahalanobis_gate(c2, mean[r_tracked], cov[r_tracked], dets, low_idx)
        m2 = hungarian(c2, max_cost=cfg.second_round_max_cost, gating="augment", solver=cfg.solver)
        upd_rows.append(r_tracked[m2.pairs[:, 0]])
        upd_dets.append(low_idx[m2.pairs[:, 1]])
        newly_lost = r_tracked[m2.unmatched_rows]
        rem_low = low_idx[m2.unmatched_cols]
        still_lost = u_pool[u_pool >= T_tr]

        # Unconfirmed tracks (not predicted, as the reference) vs remaining high detections.
        c3 = self._cost(
            track_boxes[unconfirmed],
            store.label[unconfirmed],
            ref_boxes[rem_high],
            scores[rem_high],
            labels[rem_high],
            fuse=True,
        )
        m3 = hungarian(c3, max_cost=cfg.unconfirmed_max_cost, gating="augment", solver=cfg.solver)
        upd_rows.append(unconfirmed[m3.pairs[:, 0]])
        upd_dets.append(rem_high[m3.pairs[:, 1]])
        removed_unconfirmed = unconfirmed[m3.unmatched_rows]
        rem_high = rem_high[m3.unmatched_cols]

        # UncertaintyTrack: tau2 filter, then the relaxation stage on what is left.
        rem_high = ellipse_keep(dets, rem_high, unc.tau2, unc)
        refind_relaxed = np.zeros(0, dtype=np.int64)
        if unc.relaxation:
            rem_low = ellipse_keep(dets, rem_low, unc.tau2, unc)
            cand_tracks = np.concatenate([newly_lost, still_lost]).astype(np.int64)
            cand_dets = np.concatenate([rem_high, rem_low]).astype(np.int64)
            if len(cand_tracks) and len(cand_dets):
                m4 = relaxation_match(
                    store.obs_box[cand_tracks],
                    store.obs_cov[cand_tracks],
                    dets,
                    cand_dets,
                    unc,
                    track_labels=store.label[cand_tracks] if cfg.class_aware else None,
                    solver=cfg.solver,
                )
                rows = cand_tracks[m4.pairs[:, 0]]
                cols = cand_dets[m4.pairs[:, 1]]
                upd_rows.append(rows)
                upd_dets.append(cols)
                rescued = np.isin(newly_lost, rows)
                newly_lost = newly_lost[~rescued]
                refind_relaxed = rows[rows >= T_tr]
                rem_high = rem_high[~np.isin(rem_high, cols)]

        # Batched Kalman update of every matched track.
        rows_all = np.concatenate(upd_rows).astype(np.int64)
        dets_all = np.concatenate(upd_dets).astype(np.int64)
        score = store.score.copy()
        end_frame = store.end_frame.copy()
        obs_box = store.obs_box.copy()
        obs_cov = store.obs_cov.copy()
        det_index = np.full(n_old, -1, dtype=np.int64)
        act = activated.copy()
        if len(rows_all):
            R = self._measurement_noise(mean[rows_all], dets, dets_all)
            post = self.motion.update(
                Gaussian(mean[rows_all], cov[rows_all]), _det_xyah(boxes[dets_all]), R
            )
            mean[rows_all] = post.mean
            cov[rows_all] = post.cov
            score[rows_all] = scores[dets_all]
            end_frame[rows_all] = frame_id
            obs_box[rows_all] = boxes[dets_all]
            obs_cov[rows_all] = 0.0 if dets.covariances is None else dets.covariances[dets_all]
            det_index[rows_all] = dets_all
            act[rows_all] = True

        # Births: remaining high detections with score >= det_thresh.
        births = rem_high[scores[rem_high] >= cfg.new_track_threshold]
        nb = len(births)
        birth_boxes = boxes[births]
        if unc.births_from_relaxed_boxes and dets.covariances is not None and nb:
            from ..ellipse import relax_boxes

            birth_boxes = relax_boxes(birth_boxes, dets.covariances[births], prob=unc.ellipse_prob)
        R_birth = None
        if unc.measurement_noise != "fixed" and dets.covariances is not None and nb:
            R_birth = detection_measurement_noise(
                birth_boxes, dets.covariances[births], fmt="cxcyah", mode=unc.measurement_noise
            )
        init = self.motion.initiate(_det_xyah(birth_boxes), R_birth)
        new_ids = np.arange(self._next_id, self._next_id + nb, dtype=np.int64)
        self._next_id += nb
        born = TrackStore(
            {
                "id": new_ids,
                "mean": init.mean,
                "cov": init.cov,
                "activated": np.full(nb, frame_id == 1, dtype=bool),
                "score": scores[births].copy(),
                "label": labels[births].copy(),
                "start_frame": np.full(nb, frame_id, dtype=np.int64),
                "end_frame": np.full(nb, frame_id, dtype=np.int64),
                "obs_box": boxes[births].copy(),
                "obs_cov": np.zeros((nb, 4, 4))
                if dets.covariances is None
                else dets.covariances[births].copy(),
                "det_index": births.astype(np.int64),
            }
        )
        work = TrackStore(
            {
                "id": store.id,
                "mean": mean,
                "cov": cov,
                "activated": act,
                "score": score,
                "label": store.label,
                "start_frame": store.start_frame,
                "end_frame": end_frame,
                "obs_box": obs_box,
                "obs_cov": obs_cov,
                "det_index": det_index,
            }
        ).concat(born)

        # Step 5: list bookkeeping in the reference's order.
        dead = np.zeros(n_old + nb, dtype=bool)
        dead[removed_unconfirmed] = True
        lost_flag = np.zeros(n_old + nb, dtype=bool)
        lost_flag[newly_lost] = True
        refound = np.concatenate(
            [pool[m1.pairs[:, 0]][pool[m1.pairs[:, 0]] >= T_tr], refind_relaxed]
        )
        old_tracked = np.arange(T_tr)
        kept_tracked = old_tracked[~(dead[:T_tr] | lost_flag[:T_tr])]
        tracked_list = np.concatenate([kept_tracked, np.arange(n_old, n_old + nb), refound]).astype(
            np.int64
        )
        old_lost = np.arange(T_tr, n_old)
        old_lost = old_lost[~np.isin(old_lost, refound)]
        expired = frame_id - end_frame[old_lost] > cfg.max_time_lost
        lost_list = np.concatenate([old_lost[~expired], newly_lost]).astype(np.int64)

        tracked_list, lost_list = self._remove_duplicates(work, tracked_list, lost_list)
        self._store = work.take(np.concatenate([tracked_list, lost_list]))
        self._n_tracked = len(tracked_list)
        return self._output()

    def _remove_duplicates(
        self, work: TrackStore, tracked: IntArray, lost: IntArray
    ) -> tuple[IntArray, IntArray]:
        """``remove_duplicate_stracks``: drop the younger of overlapping tracked/lost pairs."""
        if len(tracked) == 0 or len(lost) == 0:
            return tracked, lost
        boxes = _mean_to_xyxy(work.mean)
        dist = 1.0 - _iou_trusted(boxes[tracked], boxes[lost], self.config.iou_pixel_offset)
        if self.config.class_aware:
            dist = class_gate(dist, work.label[tracked], work.label[lost])
        p, q = np.nonzero(dist < self.config.duplicate_max_cost)
        if len(p) == 0:
            return tracked, lost
        age = work.end_frame - work.start_frame
        tp = age[tracked[p]]
        tq = age[lost[q]]
        drop_lost = np.zeros(len(lost), dtype=bool)
        drop_tracked = np.zeros(len(tracked), dtype=bool)
        drop_lost[q[tp > tq]] = True
        drop_tracked[p[~(tp > tq)]] = True
        return tracked[~drop_tracked], lost[~drop_lost]

    def _output(self) -> Tracks:
        s = self._store
        rows = np.flatnonzero(s.activated[: self._n_tracked])
        mean = s.mean[rows]
        J = _jac_to_xyxy(mean[:, :4], "cxcyah")
        covs = J @ s.cov[rows][:, :4, :4] @ J.swapaxes(1, 2)
        return Tracks(
            ids=s.id[rows].copy(),
            boxes=_mean_to_xyxy(mean),
            covariances=0.5 * (covs + covs.swapaxes(1, 2)),
            scores=s.score[rows].copy(),
            labels=s.label[rows].copy(),
            detection_index=s.det_index[rows].copy(),
        )

"""ByteTrack (Zhang et al., ECCV 2022) with the UncertaintyTrack extensions.

Association schedule and life cycle follow ifzhang/ByteTrack
``yolox/tracker/byte_tracker.py`` and ``matching.py`` (MIT, (c) 2021 Yifu Zhang) at
commit d1bf019. Changes: explicit frozen config, all tracks held as arrays and updated in
batches, per-detection measurement noise, optional class-aware association and frame
gaps, the extensions of SPEC section 6. With ``UncertaintyConfig()`` (all off) the output
equals the reference frame by frame (``tests/trackers/test_parity.py``).

Reference details reproduced on purpose: strict score thresholds (a score equal to a
threshold is in neither set), ``cython_bbox``'s ``+1`` IoU, ``lap.lapjv(cost_limit=...)``
gating, unconfirmed tracks are *not* predicted before their association, lost tracks
have their height velocity zeroed before prediction, and duplicate removal between the
tracked and lost lists.

Speed (docs/speed.md): one overlap computation per frame serves the three association
rounds, as a dense IoU matrix for small frames or as the list of overlapping pairs for
large ones (:mod:`..matching`); each round's assignment is split into the components of its
allowed pairs; the Kalman steps use the structure of the motion model (the batched steps of
:mod:`utrack_core.kalman`);
a frame without detections only predicts and ages the tracks. The numeric kernels come
from the configured back-end (``config.backend``, :mod:`._backend`): NumPy, or their
compiled numba twins.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..config import ByteTrackConfig
from ..consistency import GUARD, OnlineNoiseScale, SelfCalibrationConfig
from ..detections import Detections
from ..kalman import Gaussian, XYAHMotionModel, mahalanobis_sq, project, update_rows_blocks
from ..matching import _assign_augment as assign_augment
from ..matching import _best_solver as best_solver
from ..matching import _iou_pairs as iou_pairs
from ..matching import _Pairs as Pairs
from ..matching import _round_cost, _round_pairs
from ..matching import _solve_augment as solve_augment
from ..tracks import Tracks
from . import _birth_gate, _cmc, _common, _np_track, _occlusion, _selfcal
from ._backend import kernels
from ._common import check_frame, relaxation_match
from ._relative import UncertaintyReference, noise_factor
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
_EMPTY_INT = np.zeros(0, dtype=np.int64)


def _det_ref_boxes(boxes: FloatArray) -> FloatArray:
    """Return detection boxes after the reference's tlbr -> tlwh -> tlbr round trip.

    (N, 4) in Fortran order: each coordinate is contiguous, for the IoU's broadcasts.
    """
    out = boxes.T.copy()
    out[2:] -= out[:2]
    out[2:] += out[:2]
    return out.T


def _take(mask_len: int, idx: IntArray) -> BoolArray:
    m = np.zeros(mask_len, dtype=bool)
    m[idx] = True
    return m


def _left(arr: IntArray, used: IntArray) -> IntArray:
    """Entries of `arr` whose positions are not in `used` (order kept; `arr` itself if none)."""
    if len(used) == 0:
        return arr
    drop = np.zeros(len(arr), dtype=bool)  # np.zeros is a C call, np.ones a Python one
    drop[used] = True
    return arr[~drop]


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

    _obs_cov_zero = False  # what a tracker unpickled from before the flag existed reads
    _selfcal: OnlineNoiseScale | None = None  # (and before covariance_scale existed)

    def __init__(self, config: ByteTrackConfig | None = None) -> None:
        self.config = ByteTrackConfig() if config is None else config
        if not isinstance(self.config, ByteTrackConfig):
            raise TypeError(f"config must be a ByteTrackConfig, got {type(self.config).__name__}")
        self.motion = XYAHMotionModel()
        m = self.motion
        self._q_args = (
            m.std_weight_position, m.std_weight_velocity, m.aspect_std, m.aspect_velocity_std
        )
        self._solver = best_solver(self.config.solver)
        # Fixed, scaled or NSA noise: diagonal R and P0, so P stays in (position, velocity)
        # blocks.
        block = self.config.uncertainty.measurement_noise in ("fixed", "scaled", "nsa")
        self._k = kernels(self.config.backend, block_cov=block)
        self.reset()

    def reset(self) -> None:
        """Forget every track and restart ids at 1 and the frame counter at 0."""
        self._store = TrackStore.empty_like(_SPEC)
        self._n_tracked = 0  # rows [0, n_tracked) are the tracked list, the rest the lost list
        self._next_id = 1
        self.frame_id = 0
        self._reference = UncertaintyReference()
        self._ratio: FloatArray | None = None  # this frame's u / u_ref, when used
        self._nsa: FloatArray | None = None  # this frame's (1 - score)^2, with "nsa"
        # Every obs_cov is zero (no covariance has been written yet): updates without
        # covariances need not write zeros.
        self._obs_cov_zero = True
        mode = self.config.uncertainty.covariance_scale
        self._selfcal = None if mode == "fixed" else OnlineNoiseScale(
            SelfCalibrationConfig(
                statistic="innovation" if mode == "online" else "measurement",
                guard=GUARD if mode == "guarded" else None,
            )
        )

    @property
    def covariance_scale(self) -> float:
        """The factor on the detector's R (``covariance_scale`` online modes; else 1)."""
        return 1.0 if self._selfcal is None else self._selfcal.scale

    @property
    def num_tracks(self) -> int:
        """Live tracks (tracked, unconfirmed and lost)."""
        return len(self._store)

    # ------------------------------------------------------------------ helpers
    def _predict_pool(
        self, s: TrackStore, n_tracked: int, pool: BoolArray | None, gap: int
    ) -> None:
        """Predict tracked-confirmed and lost rows (mask `pool`, None = all); lost with vh = 0."""
        s.mean[n_tracked:, 7] = 0.0
        self._k.predict_xyah(s.mean, s.cov, *self._q_args, gap, pool)

    def _measurement_noise(
        self, h: FloatArray, det_idx: IntArray, diagonal: bool = False
    ) -> FloatArray:
        """R (K, 4, 4) of the fixed, scaled and NSA noise (detector: ``update_xyah_dets``).

        `h` (K,) is the prior height of each updated track. `diagonal`: the diagonals as a
        (4, K) array instead (what the block kernels take: no matrices to build).
        "jacobian" and "released" without detector covariances land here too, as fixed.
        """
        mode = self.config.uncertainty.measurement_noise
        # ByteTrack's R: std (w_p h, w_p h, 1e-1, w_p h) of the prior height h.
        k = len(h)
        if diagonal:  # the same squares as below, row by row
            diag = np.empty((4, k))
            diag[0] = diag[1] = diag[3] = np.square(self.motion.std_weight_position * h)
            aspect = self.motion.measurement_aspect_std
            diag[2] = aspect * aspect
            if self._ratio is not None and mode == "scaled":
                diag *= noise_factor(self._ratio[det_idx])
            elif self._nsa is not None:
                diag *= self._nsa.take(det_idx)
            return diag
        std = np.empty((k, 4))
        std[:, 0] = std[:, 1] = std[:, 3] = self.motion.std_weight_position * h
        std[:, 2] = self.motion.measurement_aspect_std
        var = std**2
        if self._ratio is not None and mode == "scaled":
            var *= noise_factor(self._ratio[det_idx])[:, None]
        elif self._nsa is not None:
            var *= self._nsa.take(det_idx)[:, None]
        R = np.zeros((k, 4, 4))
        R.reshape(k, 16)[:, ::5] = var
        return R

    def _gating_noise(self, dets: Detections, det_idx: IntArray) -> FloatArray:
        """Per-detection R (D, 4, 4) for gating: the detector's covariance, else fixed."""
        mode = self.config.uncertainty.measurement_noise
        if dets.covariances is not None and self.config.uncertainty.gate_noise == "detector":
            R = self._k.det_noise(
                dets.boxes.take(det_idx, 0), dets.covariances.take(det_idx, 0), "cxcyah",
                mode if mode in ("jacobian", "released") else "jacobian",
            )
            return R if self._selfcal is None else R * self._selfcal.scale
        # Fixed noise depends on the track's height; use each detection's own height instead.
        fake = np.zeros((len(det_idx), 8))
        fake[:, :4] = _np_track.det_xyah(dets.boxes.take(det_idx, 0))
        return self.motion.fixed_measurement_noise(fake)

    def _gate_terms(
        self, rows: IntArray, dets: Detections, cols: IntArray
    ) -> tuple[Gaussian, FloatArray, FloatArray]:
        """Store `rows` projected (H P H^T), detections `cols` as ``[cx, cy, a, h]``, their R."""
        s = self._store
        proj = project(Gaussian(s.mean.take(rows, 0), s.cov.take(rows, 0)), self.motion.H)
        return proj, _np_track.det_xyah(dets.boxes.take(cols, 0)), self._gating_noise(dets, cols)

    def _round(
        self,
        rel: FloatArray | Pairs,
        rows: IntArray,
        cols: IntArray,
        dets: Detections,
        *,
        fuse: bool,
        max_cost: float,
        mahalanobis: bool = True,
    ) -> IntArray:
        """One association round: local (row, col) pairs into `rows` x `cols`, by row.

        `rel` is this frame's track x detection IoU, dense (T_all, D_all) or sparse.
        `rows` must be ascending (every caller's are): the pairs then come sorted by row
        and so do the matched store rows, which the list bookkeeping of :meth:`update`
        splits with ``searchsorted``.
        """
        cfg = self.config
        if len(rows) == 0 or len(cols) == 0:
            return np.zeros((0, 2), dtype=np.int64)
        scores = dets.scores[cols]
        if isinstance(rel, Pairs):
            rpos = np.full(len(self._store), -1, dtype=np.int64)
            rpos[rows] = np.arange(len(rows))
            cpos = np.full(len(dets), -1, dtype=np.int64)
            cpos[cols] = np.arange(len(cols))
            lr, lc = rpos[rel.rows], cpos[rel.cols]
            sel = (lr >= 0) & (lc >= 0)
            lr, lc = lr[sel], lc[sel]
            cost = 1.0 - rel.iou[sel]
            if fuse and cfg.fuse_score:
                cost = 1.0 - (1.0 - cost) * scores[lc]
            keep = cost < max_cost
            if cfg.class_aware:
                keep &= self._store.label[rows][lr] == dets.labels[cols][lc]
            return assign_augment(
                lr[keep], lc[keep], cost[keep], len(rows), len(cols), max_cost, self._solver
            )
        gate = cfg.uncertainty.mahalanobis_gate if mahalanobis else None
        fused = scores if (fuse and cfg.fuse_score) else None
        if not cfg.class_aware and gate is None:
            return _round_pairs(rel, rows, cols, fused, max_cost, self._solver)
        cost = _round_cost(rel, rows, cols, fused)
        if cfg.class_aware:
            same = self._store.label[rows][:, None] == dets.labels[cols][None, :]
            cost = np.where(same, cost, np.inf)
        if gate is not None:
            d2 = mahalanobis_sq(*self._gate_terms(rows, dets, cols))
            cost = np.where(d2 <= gate, cost, np.inf)
        return solve_augment(cost, max_cost, self._solver)

    # ------------------------------------------------------------------ main entry
    def update(
        self,
        detections: Detections,
        *,
        frame_gap: int = 1,
        camera_motion: npt.ArrayLike | str | None = None,
    ) -> Tracks:
        """Advance one frame.

        Parameters
        ----------
        detections : Detections
            This frame's detections (N may be 0). Boxes xyxy pixels, scores in [0, 1];
            covariances are used by the uncertainty extensions when present.
        frame_gap : int, keyword-only
            Frames elapsed since the previous call (> 1 when frames were skipped): the
            tracks are predicted that many steps and the lost-track clock advances by it.
        camera_motion : array_like (2, 3), "innovations" or None, keyword-only
            Camera warp from the previous call's frame to this one (previous pixels to
            current pixels); every track is moved by it before the prediction
            (:mod:`utrack_core.camera_motion`). ``"innovations"``: estimate a translation
            from the tracks' predicted boxes and the high-score detections. None or the
            identity: no compensation (outputs unchanged bit for bit).

        Returns
        -------
        Tracks
            The confirmed tracks updated this frame, in the reference's list order.
        """
        dets = check_frame(detections, frame_gap)
        gap = int(frame_gap)
        self._compensate_camera(camera_motion, dets, gap)
        self.frame_id += gap
        if len(dets) == 0:
            return self._coast(gap)
        cfg = self.config
        unc = cfg.uncertainty
        frame_id = self.frame_id
        s = self._store
        n_old = len(s)
        T_tr = self._n_tracked
        n_det = len(dets)

        boxes, scores = dets.boxes, dets.scores
        valid = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        high_m = valid & (scores > cfg.high_score_threshold)
        low_m = valid & (scores > cfg.low_score_threshold) & (scores < cfg.high_score_threshold)
        k = self._k
        self._ratio = None
        # StrongSORT's NSA: std times (1 - score), from the scores alone
        self._nsa = np.square(1.0 - scores) if unc.measurement_noise == "nsa" else None
        if dets.covariances is not None and (
            unc.measurement_noise == "scaled" or unc.birth_max_uncertainty is not None
        ):
            u, entering = k.rel_uncertainty(boxes, dets.covariances, valid, high_m)
            self._ratio = self._reference.ratios_given(u, entering)
        keep1, keep2 = k.ellipse_masks(dets, unc)
        if keep1 is not None:
            low_m &= keep1
            if n_old == 0:
                high_m &= keep1
        high_idx = high_m.nonzero()[0]
        low_idx = low_m.nonzero()[0]
        ref_boxes = _det_ref_boxes(boxes)

        # Step 2: predict the pool (tracked-confirmed + lost), lost with zero height velocity.
        confirmed_m = s.activated[:T_tr]
        if np.logical_and.reduce(confirmed_m):  # (the C reduction: .all() is a Python wrapper)
            pool = np.arange(n_old)
            unconfirmed = _EMPTY_INT
            self._predict_pool(s, T_tr, None, gap)
        else:
            pool_m = np.ones(n_old, dtype=bool)
            pool_m[:T_tr] = confirmed_m
            pool = pool_m.nonzero()[0]
            unconfirmed = (~confirmed_m).nonzero()[0]  # born last frame: never predicted
            self._predict_pool(s, T_tr, pool_m, gap)
        track_boxes = _np_track.mean_to_xyxy(s.mean)

        # One overlap relation serves the three rounds (their gates reject IoU = 0).
        sparse = (
            n_old * n_det > _common.SPARSE_MIN_CELLS
            and unc.mahalanobis_gate is None
            and max(cfg.first_round_max_cost, cfg.second_round_max_cost,
                    cfg.unconfirmed_max_cost) <= 1.0
        )
        rel: FloatArray | Pairs
        if sparse:
            rel = iou_pairs(track_boxes, ref_boxes, cfg.iou_pixel_offset)
        else:
            rel = k.iou_dense(track_boxes, ref_boxes, cfg.iou_pixel_offset)

        # First association: high detections vs the pool.
        p1 = self._round(rel, pool, high_idx, dets, fuse=True, max_cost=cfg.first_round_max_cost)
        m1_rows, m1_dets = pool[p1[:, 0]], high_idx[p1[:, 1]]
        u_pool = _left(pool, p1[:, 0])
        n_left_tracked = int(u_pool.searchsorted(T_tr))  # the pool is ascending
        rem_high = _left(high_idx, p1[:, 1])

        # Second association: low detections vs the remaining *tracked* tracks.
        r_tracked = u_pool[:n_left_tracked]
        p2 = self._round(
            rel, r_tracked, low_idx, dets, fuse=False, max_cost=cfg.second_round_max_cost
        )
        m2_rows, m2_dets = r_tracked[p2[:, 0]], low_idx[p2[:, 1]]
        newly_lost = _left(r_tracked, p2[:, 0])
        rem_low = _left(low_idx, p2[:, 1])
        still_lost = u_pool[n_left_tracked:]

        # Unconfirmed tracks (not predicted, as the reference) vs remaining high detections.
        p3 = self._round(
            rel, unconfirmed, rem_high, dets, fuse=True, max_cost=cfg.unconfirmed_max_cost,
            mahalanobis=False,
        )
        m3_rows, m3_dets = unconfirmed[p3[:, 0]], rem_high[p3[:, 1]]
        removed_unconfirmed = _left(unconfirmed, p3[:, 0])
        rem_high = _left(rem_high, p3[:, 1])

        # UncertaintyTrack: tau2 filter, then the relaxation stage on what is left.
        upd_rows = [m1_rows, m2_rows, m3_rows]
        upd_dets = [m1_dets, m2_dets, m3_dets]
        refind_relaxed = _EMPTY_INT
        # tau2 filters what is left *after association*; on an empty tracker nothing was
        # associated and births pass tau1 alone (SPEC 2, as the released code).
        if keep2 is not None and n_old:
            rem_high = rem_high[keep2[rem_high]]
        if unc.relaxation:
            if keep2 is not None:
                rem_low = rem_low[keep2[rem_low]]
            cand_tracks = np.concatenate([newly_lost, still_lost])
            if unc.relaxation_max_age is not None:
                fresh = frame_id - s.end_frame[cand_tracks] <= unc.relaxation_max_age
                cand_tracks = cand_tracks[fresh]
            cand_dets = (
                rem_high if unc.relaxation_detections == "high"
                else np.concatenate([rem_high, rem_low])
            )
            if len(cand_tracks) and len(cand_dets):
                if unc.relaxation_track_box == "prediction":
                    t_box = track_boxes.take(cand_tracks, 0)
                    t_cov = k.xyah_cov_to_xyxy(s.mean, s.cov, cand_tracks)
                else:
                    t_box, t_cov = s.obs_box.take(cand_tracks, 0), s.obs_cov.take(cand_tracks, 0)
                m4 = relaxation_match(
                    t_box,
                    t_cov,
                    dets,
                    cand_dets,
                    unc,
                    track_labels=s.label[cand_tracks] if cfg.class_aware else None,
                    solver=self._solver,
                    kern=k,
                )
                rows = cand_tracks[m4[:, 0]]
                cols = cand_dets[m4[:, 1]]
                upd_rows.append(rows)
                upd_dets.append(cols)
                rescued = _take(n_old, rows)
                newly_lost = newly_lost[~rescued[newly_lost]]
                refind_relaxed = rows[rows >= T_tr]
                rem_high = rem_high[~_take(n_det, cols)[rem_high]]

        # Occlusion (docs/occlusion.md): re-find by the grown covariance, hold births back.
        if unc.refind_gate is not None and len(rem_high):
            lost_now = still_lost[~_take(n_old, refind_relaxed)[still_lost]]
            cand = np.concatenate([newly_lost, lost_now])  # ascending
            same = None if not cfg.class_aware else (
                s.label[cand][:, None] == dets.labels[rem_high][None, :])
            m5 = _occlusion.refind(*self._gate_terms(cand, dets, rem_high), unc.refind_gate,
                                   self._solver, same)
            rows, cols = cand[m5[:, 0]], rem_high[m5[:, 1]]
            upd_rows.append(rows)
            upd_dets.append(cols)
            newly_lost = newly_lost[~_take(n_old, rows)[newly_lost]]
            refind_relaxed = np.concatenate([refind_relaxed, rows[rows >= T_tr]])
            rem_high = rem_high[~_take(n_det, cols)[rem_high]]
        if unc.birth_suppression_gate is not None and len(rem_high):
            held = _occlusion.inside_any(*self._gate_terms(pool, dets, rem_high),
                                         unc.birth_suppression_gate)
            rem_high = rem_high[~held]

        # Batched Kalman update of every matched track.
        rows_all = np.concatenate(upd_rows)
        dets_all = np.concatenate(upd_dets)
        det_index = s.det_index  # this frame's detection row of each track, -1 if none
        det_index.fill(-1)
        if len(rows_all):
            matched_boxes = boxes.take(dets_all, 0)  # (ndarray.take: a third of boxes[...])
            if unc.measurement_noise in ("jacobian", "released") and dets.covariances is not None:
                self._obs_cov_zero = False
                noise_scale = unc.measurement_noise_scale
                if self._selfcal is not None:
                    # This frame's confident first-round matches, before their update.
                    noise_scale *= _selfcal.observe_matches(
                        self._selfcal, s.mean, s.cov, m1_rows, boxes, scores,
                        dets.covariances, m1_dets, unc.measurement_noise,
                        unc.measurement_noise_scale,
                    )
                k.update_xyah_dets(s.mean, s.cov, rows_all, boxes, dets.covariances, dets_all,
                                   unc.measurement_noise, noise_scale, s.obs_cov)
            else:
                diagonal = k.update_rows is update_rows_blocks
                R = self._measurement_noise(s.mean[:, 3][rows_all], dets_all, diagonal)
                k.update_rows(s.mean, s.cov, rows_all, _np_track.det_xyah(matched_boxes), R)
                if dets.covariances is not None:
                    s.obs_cov[rows_all] = dets.covariances.take(dets_all, 0)
                    self._obs_cov_zero = False
                elif not self._obs_cov_zero:  # (all zero until one is written)
                    s.obs_cov[rows_all] = 0.0
            s.score[rows_all] = scores[dets_all]
            s.end_frame[rows_all] = frame_id
            s.obs_box[rows_all] = matched_boxes
            det_index[rows_all] = dets_all
            s.activated[rows_all] = True

        # Births: remaining high detections with score >= det_thresh.
        births = rem_high[scores[rem_high] >= cfg.new_track_threshold]
        if unc.birth_max_uncertainty is not None and self._ratio is not None:
            births = births[_birth_gate.sure_births(births, self._ratio, unc.birth_max_uncertainty,
                                                    unc.birth_occlusion_exempt, boxes, track_boxes)]
        nb = len(births)
        born = self._births(dets, births, frame_id) if nb else None

        # Step 5: list bookkeeping in the reference's order.
        drop = np.zeros(T_tr, dtype=bool)
        drop[removed_unconfirmed] = True
        drop[newly_lost] = True
        # m1_rows ascends (pool ascending, pairs by row): the lost ones are its tail.
        refound = np.concatenate([m1_rows[m1_rows.searchsorted(T_tr):], refind_relaxed])
        kept_tracked = (~drop).nonzero()[0]
        old_lost = np.arange(T_tr, n_old)
        if len(refound):
            old_lost = old_lost[~_take(n_old, refound)[T_tr:]]
        expired = frame_id - s.end_frame[old_lost] > cfg.max_time_lost
        tracked_list = np.concatenate([kept_tracked, np.arange(n_old, n_old + nb), refound])
        lost_list = np.concatenate([old_lost[~expired], newly_lost])

        work = s if born is None else s.concat(born)
        post = _np_track.mean_to_xyxy(work.mean)  # posterior boxes: duplicates and output
        tracked_list, lost_list = self._remove_duplicates(work, tracked_list, lost_list, post)
        order = np.concatenate([tracked_list, lost_list])
        self._store = work.take(order)
        self._n_tracked = len(tracked_list)
        return self._output(work, tracked_list, post)

    def _compensate_camera(
        self, camera_motion: npt.ArrayLike | str | None, dets: Detections, gap: int
    ) -> None:
        """Move every track into this frame's pixels (docs/camera_motion.md)."""
        if camera_motion is None:
            return
        s = self._store

        def preview() -> tuple[FloatArray, FloatArray]:
            rows = np.flatnonzero(s.activated[: self._n_tracked])
            high = dets.boxes[dets.scores > self.config.high_score_threshold]
            return _cmc.predicted_boxes(s.mean[rows], gap, xyah=True), high

        A = _cmc.camera_warp_of(camera_motion, preview)
        if A is None:
            return
        if self._k.update_rows is update_rows_blocks:
            # A rotation or shear couples cx and cy: the block kernels would be wrong.
            self._k = kernels(self.config.backend)
        _cmc.warp_bytetrack_store(s, A)

    def _births(self, dets: Detections, births: IntArray, frame_id: int) -> TrackStore:
        """Start tracks (unconfirmed unless on frame 1) for detection rows `births`."""
        unc = self.config.uncertainty
        nb = len(births)
        boxes = dets.boxes.take(births, 0)
        covs = None if dets.covariances is None else dets.covariances.take(births, 0)
        if covs is not None:
            self._obs_cov_zero = False
        birth_boxes = boxes
        if unc.births_from_relaxed_boxes and covs is not None:
            birth_boxes = self._k.relaxed(boxes, covs, unc.ellipse_prob)
        R_birth = None
        if unc.measurement_noise in ("jacobian", "released") and covs is not None:
            R_birth = self._k.det_noise(birth_boxes, covs, "cxcyah", unc.measurement_noise)
            if self._selfcal is not None:
                R_birth *= self._selfcal.scale
        init = self.motion.initiate(_np_track.det_xyah(birth_boxes), R_birth)
        if unc.measurement_noise == "scaled" and self._ratio is not None:
            # The baseline's initial position uncertainty, scaled as the detection's R.
            init.cov[:, :4, :4] *= noise_factor(self._ratio[births])[:, None, None]
        new_ids = np.arange(self._next_id, self._next_id + nb, dtype=np.int64)
        self._next_id += nb
        return TrackStore.from_fields(
            self._store,
            {
                "id": new_ids,
                "mean": init.mean,
                "cov": init.cov,
                "activated": np.full(nb, frame_id == 1, dtype=bool),
                "score": dets.scores[births],
                "label": dets.labels[births],
                "start_frame": np.full(nb, frame_id, dtype=np.int64),
                "end_frame": np.full(nb, frame_id, dtype=np.int64),
                "obs_box": boxes,
                "obs_cov": np.zeros((nb, 4, 4)) if covs is None else covs,
                "det_index": births,
            },
        )

    def _coast(self, gap: int) -> Tracks:
        """Advance a frame without detections: predict, lose tracked tracks, expire old ones.

        Equals the general path with N = 0: no association can match, unconfirmed tracks
        are removed, confirmed tracked ones become lost (after the older lost ones), and
        nothing is output.
        """
        s = self._store
        T_tr, n_old = self._n_tracked, len(s)
        if n_old == 0:
            return Tracks.empty()
        confirmed_m = s.activated[:T_tr]
        if confirmed_m.all():
            self._predict_pool(s, T_tr, None, gap)
            newly_lost = np.arange(T_tr)
        else:
            newly_lost = confirmed_m.nonzero()[0]
            pool_m = np.ones(n_old, dtype=bool)
            pool_m[:T_tr] = confirmed_m
            self._predict_pool(s, T_tr, pool_m, gap)
        old_lost = np.arange(T_tr, n_old)
        alive = old_lost[self.frame_id - s.end_frame[T_tr:] <= self.config.max_time_lost]
        s["det_index"] = np.full(n_old, -1, dtype=np.int64)
        self._store = s.take(np.concatenate([alive, newly_lost]))
        self._n_tracked = 0
        return Tracks.empty()

    def _remove_duplicates(
        self,
        work: TrackStore,
        tracked: IntArray,
        lost: IntArray,
        boxes: FloatArray | None = None,
    ) -> tuple[IntArray, IntArray]:
        """``remove_duplicate_stracks``: drop the younger of overlapping tracked/lost pairs."""
        if len(tracked) == 0 or len(lost) == 0:
            return tracked, lost
        cfg = self.config
        if boxes is None:
            boxes = _np_track.mean_to_xyxy(work.mean)
        tb, lb = boxes.take(tracked, 0), boxes.take(lost, 0)
        if len(tracked) * len(lost) > _common.SPARSE_MIN_CELLS and cfg.duplicate_max_cost <= 1.0:
            rel = iou_pairs(tb, lb, cfg.iou_pixel_offset)
            hit = (1.0 - rel.iou) < cfg.duplicate_max_cost
            p, q = rel.rows[hit], rel.cols[hit]
        else:
            # The shorter list as the rows: the IoU's broadcasts then run along the longer
            # one (the same values either way: its sums and min/max commute).
            if len(lost) < len(tracked):
                dist = self._k.iou_dense(lb, tb, cfg.iou_pixel_offset).T
            else:
                dist = self._k.iou_dense(tb, lb, cfg.iou_pixel_offset)
            np.subtract(1.0, dist, out=dist)
            p, q = (dist < cfg.duplicate_max_cost).nonzero()
        if cfg.class_aware and len(p):
            same = work.label[tracked[p]] == work.label[lost[q]]
            p, q = p[same], q[same]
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

    def _output(self, work: TrackStore, tracked: IntArray, post: FloatArray) -> Tracks:
        """Report the confirmed tracks of the tracked list.

        `work` is this frame's store before its final reordering (births included),
        `tracked` the tracked list's rows in it and `post` (T, 4) its posterior boxes.
        """
        rows = tracked[work.activated[tracked]]
        k = self._k
        boxes = post.take(rows, 0)
        ids, scores, labels, det_index = (
            work.id[rows], work.score[rows], work.label[rows], work.det_index[rows]
        )
        covs = k.xyah_cov_to_xyxy(work.mean, work.cov, rows)
        return Tracks._trusted(ids, boxes, covs, scores, labels, det_index)

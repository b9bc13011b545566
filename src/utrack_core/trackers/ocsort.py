"""OC-SORT (Cao et al., CVPR 2023) with the UncertaintyTrack extensions.

Follows noahcao/OC_SORT ``trackers/ocsort_tracker/ocsort.py``, ``association.py`` and
``kalmanfilter.py`` (MIT, (c) 2022 Jinkun Cao) at commit 8462e7e. Changes: explicit frozen
config, all tracks held as arrays and predicted/updated in batches, observation-centric
re-update (ORU) replayed from a saved Gaussian instead of a copied object ``__dict__``,
per-detection measurement noise, optional class-aware association and frame gaps, and
the extensions of SPEC section 7. With ``UncertaintyConfig()`` the output equals the
reference frame by frame (``tests/trackers/test_parity.py``).

Reference details reproduced on purpose: the one-to-one shortcut of the first
association, matches with ``IoU < iou_threshold`` dropped after solving, the order in
which unmatched detections start tracks, ORU applying the new observation twice (as the
last virtual observation and then for real), and the output rules (reversed creation
order, last observation as box, KF state for tracks born this frame).

Speed (docs/speed.md): the first association is a dense assignment by the reference's
definition (its direction term gives every pair a cost), solved with the fastest
installed solver; the OCR and BYTE rounds only gain from overlapping pairs and are solved
on those (:mod:`..matching`); every matched track of a frame is observed in one batched
Kalman update (the batched steps of :mod:`utrack_core.kalman`); the uncertainty kernels skip
repeated validation. The numeric kernels come from the configured back-end
(``config.backend``, :mod:`._backend`): NumPy, or their compiled numba twins.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..config import OCSORTConfig
from ..detections import Detections
from ..errors import UtrackError
from ..kalman import Gaussian, SORTMotionModel, XYAHMotionModel, mahalanobis_sq, project
from ..matching import _assign_max_weight as assign_max_weight
from ..matching import _best_solver as best_solver
from ..matching import _iou_pairs as iou_pairs
from ..matching import _solve_full as solve_full
from ..tracks import Tracks
from . import _birth_gate, _cmc, _common, _np_track, _occlusion
from ._backend import kernels
from ._common import check_frame, relaxation_match
from ._relative import UncertaintyReference, noise_factor
from ._store import TrackStore

__all__ = ["OCSORT"]

_EMPTY_INT = np.zeros(0, dtype=np.int64)
_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)


def _spec(delta_t: int, dim: int = 7) -> dict[str, tuple[tuple[int, ...], object]]:
    """Track fields; `dim` is the filter state: 7 (SORT's) or 8 (``[cx, cy, a, h]`` + v)."""
    return {
        "id": ((), np.int64),
        "mean": ((dim,), np.float64),
        "cov": ((dim, dim), np.float64),
        "age": ((), np.int64),
        "hits": ((), np.int64),
        "hit_streak": ((), np.int64),
        "time_since_update": ((), np.int64),
        "last_obs": ((5,), np.float64),  # [x1, y1, x2, y2, score]; -1s before any update
        "obs_cov": ((4, 4), np.float64),
        "label": ((), np.int64),
        "velocity": ((2,), np.float64),  # (dy, dx) unit direction
        "has_velocity": ((), np.bool_),
        "ring_obs": ((delta_t, 5), np.float64),  # observations by age % delta_t
        "ring_age": ((delta_t,), np.int64),
        "last_z": ((4,), np.float64),  # last observation in the filter's measurement space
        "observed": ((), np.bool_),
        "frozen": ((), np.bool_),
        "saved_mean": ((dim,), np.float64),
        "saved_cov": ((dim, dim), np.float64),
        "saved_offset": ((), np.int64),  # frames from the last observation to the saved prior
        "det_index": ((), np.int64),
        "tentative": ((), np.bool_),  # born uncertain, not yet matched birth_persistence times
    }


def _last_stage_only(s: TrackStore) -> BoolArray:
    """(T,) tentative tracks born last frame: matched after the others (ByteTrack's rule)."""
    return np.asarray(s.tentative & (s.hit_streak == 0), dtype=bool)


def _mask(n: int, idx: IntArray) -> BoolArray:
    m = np.zeros(n, dtype=bool)
    m[idx] = True
    return m


class OCSORT:
    """OC-SORT multi-object tracker (optionally with the UncertaintyTrack extensions).

    Parameters
    ----------
    config : OCSORTConfig, optional
        Hyperparameters; defaults are the official MOT17 ones.

    Notes
    -----
    Call :meth:`update` once per frame, empty frames included. Detections of zero width
    or height are ignored (the ``[cx, cy, s, r]`` model needs a finite aspect ratio).

    Examples
    --------
    >>> tracker = OCSORT()
    >>> tracker.update(Detections(boxes=[[10., 10., 50., 90.]], scores=[0.9])).ids.tolist()
    [1]
    """

    def __init__(self, config: OCSORTConfig | None = None) -> None:
        self.config = OCSORTConfig() if config is None else config
        if not isinstance(self.config, OCSORTConfig):
            raise TypeError(f"config must be an OCSORTConfig, got {type(self.config).__name__}")
        scale_mode = self.config.uncertainty.covariance_scale
        if scale_mode != "fixed":
            raise UtrackError(
                f"uncertainty.covariance_scale={scale_mode!r} applies to ByteTrack only "
                "(OC-SORT's calibrated filter uses SORT's fixed R); set it to 'fixed'"
            )
        self.motion = SORTMotionModel()
        self.motion_xyah = XYAHMotionModel()  # the model of ocsort_motion_noise="xyah"
        self._q_diag = np.asarray(self.motion.process_noise_diag, dtype=np.float64)
        self._r_diag = np.asarray(self.motion.measurement_noise_diag, dtype=np.float64)
        m = self.motion_xyah
        self._q_args = (
            m.std_weight_position, m.std_weight_velocity, m.aspect_std, m.aspect_velocity_std
        )
        # ocsort_motion_noise="xyah": the filter state is ByteTrack's [cx, cy, a, h, v...].
        self._xyah = self.config.uncertainty.ocsort_motion_noise == "xyah"
        self._solver = best_solver(self.config.solver)
        self._k = kernels(self.config.backend)
        self.reset()

    def reset(self) -> None:
        """Forget every track; ids restart at 1 and the frame counter at 0."""
        self._store = TrackStore.empty_like(_spec(self.config.delta_t, 8 if self._xyah else 7))
        self._next_id = 1
        self.frame_count = 0
        self._prev_all: tuple[TrackStore, FloatArray] | None = None
        self._reference = UncertaintyReference()
        self._ratio: FloatArray | None = None  # this frame's u / u_ref, when used

    @property
    def num_tracks(self) -> int:
        """Live tracks."""
        return len(self._store)

    # ------------------------------------------------------------------ Kalman helpers
    def _fixed_R(self, n: int) -> FloatArray:
        R = np.zeros((n, 4, 4))
        R.reshape(n, 16)[:, ::5] = self.motion.measurement_noise_diag
        return R

    # The filter's state space: SORT's [cx, cy, s, r] or, with "xyah", ByteTrack's.
    def _to_z(self, boxes: FloatArray) -> FloatArray:
        """Measurements (K, 4) of xyxy boxes (K, 4) in the filter's space."""
        return _np_track.det_xyah(boxes) if self._xyah else _np_track.xyxy_to_z(boxes)

    def _to_boxes(self, mean: FloatArray) -> FloatArray:
        """Boxes xyxy (T, 4) of filter states (T, 7 or 8)."""
        return _np_track.mean_to_xyxy(mean) if self._xyah else _np_track.x_to_xyxy(mean)

    def _box_cov(self, s: TrackStore, rows: IntArray) -> FloatArray:
        """Covariances (K, 4, 4) in xyxy of the filter states of `rows`."""
        if self._xyah:
            return self._k.xyah_cov_to_xyxy(s.mean, s.cov, rows)
        return self._k.sort_cov_to_xyxy(s.mean, s.cov, rows)

    def _xyah_R(self, prior: FloatArray, dets: Detections, idx: IntArray) -> FloatArray:
        """R (K, 4, 4) in ``[cx, cy, a, h]``: the detector's, else ByteTrack's of `prior`."""
        mode = self.config.uncertainty.measurement_noise
        if mode in ("jacobian", "released") and dets.covariances is not None and len(idx):
            return self._scaled(
                self._k.det_noise(dets.boxes[idx], dets.covariances[idx], "cxcyah", mode)
            )
        R = self.motion_xyah.fixed_measurement_noise(prior)
        if mode == "nsa":
            R *= _nsa_factor(dets, idx)
        return R

    def _scaled(self, R_det: FloatArray) -> FloatArray:
        """`R_det` times ``measurement_noise_scale`` (unchanged at 1)."""
        scale = self.config.uncertainty.measurement_noise_scale
        return R_det if scale == 1.0 else R_det * scale

    def _det_R(self, dets: Detections, idx: IntArray) -> FloatArray:
        mode = self.config.uncertainty.measurement_noise
        if mode == "scaled" and self._ratio is not None:
            R = self._fixed_R(len(idx))
            R *= noise_factor(self._ratio[idx])[:, None, None]
            return R
        if mode == "nsa":
            R = self._fixed_R(len(idx))
            R *= _nsa_factor(dets, idx)
            return R
        if mode in ("fixed", "scaled") or dets.covariances is None or len(idx) == 0:
            return self._fixed_R(len(idx))
        return self._scaled(
            self._k.det_noise(dets.boxes[idx], dets.covariances[idx], "cxcysr", mode)
        )

    def _observe(self, s: TrackStore, rows: IntArray, dets: Detections, idx: IntArray) -> None:
        """``KalmanBoxTracker.update(bbox)`` for matched rows (in place on the store arrays)."""
        if len(rows) == 0:
            return
        dt = self.config.delta_t
        k = self._k
        boxes5 = np.empty((len(idx), 5))
        boxes5[:, :4] = dets.boxes[idx]
        boxes5[:, 4] = dets.scores[idx]
        age = s.age[rows]
        # Velocity direction from the observation delta_t steps back (or the closest newer one).
        cached = self._prev_all
        prev = cached[1][rows] if cached is not None and cached[0] is s else (
            k.previous_obs(s.last_obs, s.ring_obs, s.ring_age, s.age, rows, dt)
        )
        has_prev = s.last_obs[rows].sum(axis=1) >= 0
        if has_prev.any():
            vel = _np_track.direction(prev[has_prev, :4], boxes5[has_prev, :4])
            s.velocity[rows[has_prev]] = vel
            s.has_velocity[rows[has_prev]] = True
        s.last_obs[rows] = boxes5
        s.obs_cov[rows] = 0.0 if dets.covariances is None else dets.covariances[idx]
        gaps = s.time_since_update[rows]
        slot_now = age % dt
        s.ring_obs[rows, slot_now] = boxes5
        s.ring_age[rows, slot_now] = age
        s.time_since_update[rows] = 0
        s.hits[rows] += 1
        s.hit_streak[rows] += 1
        s.det_index[rows] = idx
        z = self._to_z(boxes5[:, :4])
        if self._xyah:
            R = self._xyah_R(s.mean[rows], dets, idx)
        else:
            R = self._det_R(dets, idx)
        # ORU: tracks re-found after a gap replay a linear virtual trajectory first.
        oru = ~s.observed[rows] & s.frozen[rows]
        if oru.any():
            if self._xyah:
                self._replay_xyah(s, rows[oru], z[oru], gaps[oru], R[oru])
            else:
                self._replay(s, rows[oru], z[oru], gaps[oru])
        k.update_rows(s.mean, s.cov, rows, z, R)
        s.observed[rows] = True
        s.last_z[rows] = z

    def _replay(self, s: TrackStore, rows: IntArray, z2: FloatArray, gaps_int: IntArray) -> None:
        """Observation-centric re-update along a constant-velocity virtual path.

        `gaps_int` (K,) are the frames between the last observation and `z2` (K, 4); the
        virtual observations have SORT's R and the motion noise SORT's Q.
        """
        mean = s.saved_mean[rows]
        cov = s.saved_cov[rows]
        self._k.replay_sort(mean, cov, s.last_z[rows], z2, gaps_int, s.saved_offset[rows],
                            self._r_diag, self._q_diag)
        s.mean[rows] = mean
        s.cov[rows] = cov
        s.frozen[rows] = False

    def _replay_xyah(
        self, s: TrackStore, rows: IntArray, z2: FloatArray, gaps_int: IntArray,
        R_new: FloatArray,
    ) -> None:
        """ORU in ``[cx, cy, a, h]`` along the path of :func:`utrack_core.kalman.replay_sort`.

        Centre, width and height move linearly from the last observation to `z2`; every
        virtual observation has the new one's noise `R_new` (K, 4, 4); the motion model is
        ByteTrack's.
        """
        mean = s.saved_mean[rows]
        cov = s.saved_cov[rows]
        z1 = s.last_z[rows]
        g = gaps_int.astype(np.float64)
        w1, w2 = z1[:, 2] * z1[:, 3], z2[:, 2] * z2[:, 3]
        d = np.stack([(z2[:, 0] - z1[:, 0]) / g, (z2[:, 1] - z1[:, 1]) / g,
                      (w2 - w1) / g, (z2[:, 3] - z1[:, 3]) / g], axis=1)
        offset = s.saved_offset[rows]
        k = self._k
        for i in range(int(offset.min()) - 1, int(gaps_int.max())):
            a_idx = np.flatnonzero((i >= offset - 1) & (i < gaps_int))
            if not len(a_idx):
                continue
            step = float(i + 1)
            h = z1[a_idx, 3] + step * d[a_idx, 3]
            zi = np.stack([z1[a_idx, 0] + step * d[a_idx, 0], z1[a_idx, 1] + step * d[a_idx, 1],
                           (w1[a_idx] + step * d[a_idx, 2]) / h, h], axis=1)
            mean[a_idx], cov[a_idx] = k.update_h(mean[a_idx], cov[a_idx], zi, R_new[a_idx])
            more = a_idx[i < gaps_int[a_idx] - 1]
            if len(more):
                pm, pc = mean[more], cov[more]
                k.predict_xyah(pm, pc, *self._q_args, 1, None)
                mean[more], cov[more] = pm, pc
        s.mean[rows] = mean
        s.cov[rows] = cov
        s.frozen[rows] = False

    def _predict(self, s: TrackStore, gap: int) -> None:
        """Predict every row `gap` frames (ByteTrack's model with "xyah", else SORT's)."""
        if self._xyah:
            self._k.predict_xyah(s.mean, s.cov, *self._q_args, gap, None)
        else:
            self._k.predict_sort(s.mean, s.cov, self._q_diag, gap)

    def _miss(self, s: TrackStore, rows: IntArray) -> None:
        """``kf.update(None)``: freeze the prior of the first missed frame for ORU."""
        if len(rows) == 0:
            return
        f = rows[s.observed[rows]]
        s.saved_mean[f] = s.mean[f]
        s.saved_cov[f] = s.cov[f]
        s.saved_offset[f] = s.time_since_update[f]
        s.frozen[f] = True
        s.observed[rows] = False

    # ------------------------------------------------------------------ association
    def _first_association(
        self, s: TrackStore, dets: Detections, det_idx: IntArray, trk_boxes: FloatArray,
        rows: IntArray | None = None,
    ) -> tuple[IntArray, IntArray, IntArray]:
        """``associate`` of `trk_boxes`, store rows `rows` (None: all); (D, T)-indexed."""
        cfg = self.config
        D, T = len(det_idx), len(trk_boxes)
        if T == 0:
            return _EMPTY_PAIRS, np.arange(D), _EMPTY_INT
        if D == 0:
            return _EMPTY_PAIRS, _EMPTY_INT, np.arange(T)
        prev_all = self._k.previous_obs(s.last_obs, s.ring_obs, s.ring_age, s.age, None,
                                        cfg.delta_t)
        # The observation history does not change before _observe: reuse it there.
        self._prev_all = (s, prev_all)
        sub = (prev_all, s.hits, s.has_velocity, s.velocity) if rows is None else (
            prev_all[rows], s.hits[rows], s.has_velocity[rows], s.velocity[rows])
        cost, iou = self._k.first_round_cost(
            *sub, dets.boxes[det_idx], dets.scores[det_idx], trk_boxes, cfg.inertia)
        allowed = self._allowed(s, dets, det_idx, rows)
        if allowed is not None:
            iou = np.where(allowed, iou, 0.0)
            cost = np.where(allowed, cost, 0.0)
        a = iou > cfg.iou_threshold
        if a.sum(1).max() == 1 and a.sum(0).max() == 1:
            matched = np.argwhere(a).astype(np.int64)
        else:
            # Rows are detections here, as in the reference (lap breaks ties by row order).
            np.add(cost, iou, out=cost)
            np.negative(cost, out=cost)
            matched = solve_full(cost, self._solver)
        um_d = np.flatnonzero(~_mask(D, matched[:, 0]))
        um_t = np.flatnonzero(~_mask(T, matched[:, 1]))
        low = iou[matched[:, 0], matched[:, 1]] < cfg.iou_threshold
        if low.any():
            um_d = np.concatenate([um_d, matched[low, 0]])
            um_t = np.concatenate([um_t, matched[low, 1]])
            matched = matched[~low]
        return matched, um_d, um_t

    def _allowed(
        self, s: TrackStore, dets: Detections, det_idx: IntArray, trk_rows: IntArray | None
    ) -> BoolArray | None:
        """(D, T) mask of pairs allowed by the class and Mahalanobis options, or None."""
        cfg = self.config
        gate = cfg.uncertainty.mahalanobis_gate
        if not cfg.class_aware and gate is None:
            return None
        labels = s.label if trk_rows is None else s.label[trk_rows]
        mask = None
        if cfg.class_aware:
            mask = dets.labels[det_idx][:, None] == labels[None, :]
        if gate is not None and len(det_idx) and len(labels):
            g = (mahalanobis_sq(*self._gate_terms(s, dets, det_idx, trk_rows)) <= gate).T
            mask = g if mask is None else (mask & g)
        return mask

    def _gate_terms(
        self, s: TrackStore, dets: Detections, det_idx: IntArray, trk_rows: IntArray | None
    ) -> tuple[Gaussian, FloatArray, FloatArray]:
        """Tracks `trk_rows` (None: all) projected, detections `det_idx` as z, their R."""
        cfg = self.config
        mean = s.mean if trk_rows is None else s.mean[trk_rows]
        cov = s.cov if trk_rows is None else s.cov[trk_rows]
        H = self.motion_xyah.H if self._xyah else self.motion.H
        proj = project(Gaussian(mean, cov), H)
        z = self._to_z(dets.boxes[det_idx])
        if dets.covariances is not None and cfg.uncertainty.gate_noise == "detector":
            mode = cfg.uncertainty.measurement_noise
            R = self._k.det_noise(dets.boxes[det_idx], dets.covariances[det_idx],
                                  "cxcyah" if self._xyah else "cxcysr",
                                  mode if mode in ("jacobian", "released") else "jacobian")
        elif self._xyah:
            fake = np.zeros((len(det_idx), 8))
            fake[:, :4] = z
            R = self.motion_xyah.fixed_measurement_noise(fake)
        else:
            R = self._fixed_R(len(det_idx))
        return proj, z, R

    def _iou_rematch(
        self,
        left_boxes: FloatArray,
        trk_boxes: FloatArray,
        s: TrackStore,
        dets: Detections,
        det_idx: IntArray,
        trk_rows: IntArray,
    ) -> tuple[IntArray, bool]:
        """OCR / BYTE stage: plain IoU assignment, pairs below the threshold skipped.

        Returns the (left, track) pairs and whether the assignment ran at all (the reference
        only solves, and re-sorts its unmatched lists, when some IoU exceeds the threshold).
        The full assignment of ``-IoU`` pairs the same overlapping boxes as the maximum-IoU
        matching of the overlapping pairs, which is what large frames solve.
        """
        thr = self.config.iou_threshold
        n_l, n_t = len(left_boxes), len(trk_boxes)
        allowed = self._allowed(s, dets, det_idx, trk_rows)
        gate = self.config.uncertainty.mahalanobis_gate
        if n_l * n_t > _common.SPARSE_MIN_CELLS and gate is None:
            rel = iou_pairs(left_boxes, trk_boxes, 0.0)
            r, c, iou = rel.rows, rel.cols, rel.iou
            if allowed is not None:
                keep = allowed[r, c]
                r, c, iou = r[keep], c[keep], iou[keep]
            if len(iou) == 0 or not iou.max() > thr:
                return _EMPTY_PAIRS, False
            pairs = assign_max_weight(r, c, iou, n_l, n_t, self._solver)
            # IoU of each matched pair: look its (row, col) key up among the edges'.
            keys = r * n_t + c
            order = np.argsort(keys)
            at = order[np.searchsorted(keys, pairs[:, 0] * n_t + pairs[:, 1], sorter=order)]
            return pairs[iou[at] >= thr], True
        iou_m = self._k.iou_dense(left_boxes, trk_boxes, 0.0)
        if allowed is not None:
            iou_m = np.where(allowed, iou_m, 0.0)
        if iou_m.size == 0 or not iou_m.max() > thr:
            return _EMPTY_PAIRS, False
        pairs = solve_full(-iou_m, self._solver)
        return pairs[iou_m[pairs[:, 0], pairs[:, 1]] >= thr], True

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
            This frame's detections (N may be 0), xyxy pixels.
        frame_gap : int, keyword-only
            Frames elapsed since the previous call: tracks are predicted through the
            skipped frames and ``time_since_update``/``max_age`` count frames.
        camera_motion : array_like (2, 3), "innovations" or None, keyword-only
            Camera warp from the previous call's frame to this one; every track, its last
            observation, observation history, direction and ORU state are moved by it
            before the prediction (:mod:`utrack_core.camera_motion`). ``"innovations"``:
            a translation estimated from the tracks' predictions and the high-score
            detections. None or the identity: outputs unchanged bit for bit.

        Returns
        -------
        Tracks
            Tracks output by OC-SORT's rules, in the reference's (reversed creation) order.
        """
        dets = check_frame(detections, frame_gap)
        cfg = self.config
        unc = cfg.uncertainty
        gap = int(frame_gap)
        self._compensate_camera(camera_motion, dets, gap)
        self.frame_count += gap
        self._prev_all = None
        boxes, scores = dets.boxes, dets.scores
        valid = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        high_m = valid & (scores > cfg.det_threshold)
        second_m = valid & (scores > cfg.low_score_threshold) & (scores < cfg.det_threshold)
        k = self._k
        self._ratio = None
        if dets.covariances is not None and (
            unc.measurement_noise == "scaled" or unc.birth_max_uncertainty is not None
        ):
            u, entering = k.rel_uncertainty(boxes, dets.covariances, valid, high_m)
            self._ratio = self._reference.ratios_given(u, entering)
        keep1, keep2 = k.ellipse_masks(dets, unc)
        if keep1 is not None:
            high_m &= keep1
            second_m &= keep1
        high = np.flatnonzero(high_m)
        second = np.flatnonzero(second_m)

        s = self._store
        s["det_index"] = -1
        # Predict every track (with the reference's non-negative area clamp).
        if len(s):
            self._predict(s, gap)
            s.age[:] += gap
            s.hit_streak[s.time_since_update > 0] = 0
            s.time_since_update[:] += gap
            pred = self._to_boxes(s.mean)
            ok = ~np.isnan(pred).any(axis=1)
            if not ok.all():
                s = s.take(ok)
                pred = pred[ok]
        else:
            pred = np.zeros((0, 4))

        fresh = _last_stage_only(s)  # matched once, a tentative track competes everywhere
        tent = np.flatnonzero(fresh)
        if len(tent):
            conf = np.flatnonzero(~fresh)
            matched, um_d, um_t = self._first_association(s, dets, high, pred[conf], conf)
            matched[:, 1], um_t = conf[matched[:, 1]], conf[um_t]
        else:
            matched, um_d, um_t = self._first_association(s, dets, high, pred)
        obs_rows = [matched[:, 1]]
        obs_dets = [high[matched[:, 0]]]

        if cfg.use_byte and len(second) and len(um_t):
            pairs, solved = self._iou_rematch(
                boxes[second], pred[um_t], s, dets, second, um_t
            )
            if solved:
                rows = um_t[pairs[:, 1]]
                obs_rows.append(rows)
                obs_dets.append(second[pairs[:, 0]])
                um_t = np.flatnonzero(_mask(len(s), um_t) & ~_mask(len(s), rows))
                second = second[~_mask(len(second), pairs[:, 0])]

        if len(um_d) and len(um_t):
            left = high[um_d]
            # OCR: last observations of the unmatched tracks (unchanged by this frame's updates)
            pairs, solved = self._iou_rematch(
                boxes[left], s.last_obs[um_t, :4], s, dets, left, um_t
            )
            if solved:
                rows = um_t[pairs[:, 1]]
                obs_rows.append(rows)
                obs_dets.append(left[pairs[:, 0]])
                um_d = np.flatnonzero(_mask(len(high), um_d) & ~_mask(len(high), um_d[pairs[:, 0]]))
                um_t = np.flatnonzero(_mask(len(s), um_t) & ~_mask(len(s), rows))

        # UncertaintyTrack: tau2, then relaxation between what is left. On an empty
        # tracker nothing was associated: births pass tau1 alone (SPEC 2).
        if keep2 is not None and len(s):
            um_d = um_d[keep2[high[um_d]]]
        if unc.relaxation and len(um_t):
            use_low = cfg.use_byte and unc.relaxation_detections == "all"
            extra = second[keep2[second]] if (use_low and keep2 is not None) else (
                second if use_low else _EMPTY_INT
            )
            cand_all = np.concatenate([high[um_d], extra])
            trk_m = s.hits[um_t] > 0
            if unc.relaxation_max_age is not None:
                trk_m &= s.time_since_update[um_t] <= unc.relaxation_max_age
            trk = um_t[trk_m]
            if len(cand_all) and len(trk):
                if unc.relaxation_track_box == "prediction":
                    t_box, t_cov = pred[trk], self._box_cov(s, trk)
                else:
                    t_box, t_cov = s.last_obs[trk, :4], s.obs_cov[trk]
                m = relaxation_match(
                    t_box,
                    t_cov,
                    dets,
                    cand_all,
                    unc,
                    track_labels=s.label[trk] if cfg.class_aware else None,
                    solver=self._solver,
                    kern=k,
                )
                rows = trk[m[:, 0]]
                cols = cand_all[m[:, 1]]
                obs_rows.append(rows)
                obs_dets.append(cols)
                um_t = um_t[~_mask(len(s), rows)[um_t]]
                um_d = um_d[~_mask(len(dets), cols)[high[um_d]]]

        # Occlusion (docs/occlusion.md): re-find by the grown covariance.
        if unc.refind_gate is not None and len(um_t) and len(um_d):
            left = high[um_d]
            same = None if not cfg.class_aware else (
                s.label[um_t][:, None] == dets.labels[left][None, :])
            m5 = _occlusion.refind(*self._gate_terms(s, dets, left, um_t), unc.refind_gate,
                                   self._solver, same)
            obs_rows.append(um_t[m5[:, 0]])
            obs_dets.append(left[m5[:, 1]])
            um_t = um_t[~_mask(len(um_t), m5[:, 0])]
            um_d = um_d[~_mask(len(um_d), m5[:, 1])]

        if len(tent) and len(um_d):  # as ByteTrack's unconfirmed round: plain IoU
            left = high[um_d]
            pairs, _ = self._iou_rematch(boxes[left], pred[tent], s, dets, left, tent)
            obs_rows.append(tent[pairs[:, 1]])
            obs_dets.append(left[pairs[:, 0]])
            if len(pairs):  # (the reference's order of um_d is kept when nothing matched)
                um_d = np.flatnonzero(_mask(len(high), um_d) & ~_mask(len(high), um_d[pairs[:, 0]]))
                tent = tent[~_mask(len(tent), pairs[:, 1])]
        um_t = np.concatenate([um_t, tent])  # an unmatched tentative track is removed below
        # Every match of the frame in one batch (the stages matched disjoint tracks).
        self._observe(s, np.concatenate(obs_rows), dets, np.concatenate(obs_dets))
        self._miss(s, um_t)
        if unc.birth_persistence is not None:
            s.tentative[s.hit_streak >= unc.birth_persistence] = False

        # Births, in the reference's order of unmatched detections.
        births = high[um_d]
        doubt = np.zeros(len(births), dtype=bool)
        dying = s.tentative & (s.time_since_update > 0)  # removed below: no say in births
        live = np.flatnonzero(~dying) if dying.any() else None  # None: every track
        if unc.birth_max_uncertainty is not None and self._ratio is not None:
            doubt = ~_birth_gate.sure_births(births, self._ratio, unc.birth_max_uncertainty,
                                             unc.birth_occlusion_exempt, boxes,
                                             pred if live is None else pred[live])
            if unc.birth_persistence is None:
                births, doubt = births[~doubt], doubt[~doubt]
        if unc.birth_suppression_gate is not None and len(births) and len(s):
            keep = ~_occlusion.inside_any(*self._gate_terms(s, dets, births, live),
                                          unc.birth_suppression_gate)
            births, doubt = births[keep], doubt[keep]
        if len(births):
            born = self._births(s, dets, births)
            born["tentative"] = doubt
            s = s.concat(born)

        out = self._output(s)
        alive = (s.time_since_update <= cfg.effective_max_age) & ~(
            s.tentative & (s.time_since_update > 0))
        self._store = s if alive.all() else s.take(alive)
        return out

    def _compensate_camera(
        self, camera_motion: npt.ArrayLike | str | None, dets: Detections, gap: int
    ) -> None:
        """Move every track into this frame's pixels (docs/camera_motion.md)."""
        if camera_motion is None:
            return
        s = self._store

        def preview() -> tuple[FloatArray, FloatArray]:
            rows = np.flatnonzero(s.time_since_update == 0)
            high = dets.boxes[dets.scores > self.config.det_threshold]
            return _cmc.predicted_boxes(s.mean[rows], gap, xyah=self._xyah), high

        A = _cmc.camera_warp_of(camera_motion, preview)
        if A is not None:
            _cmc.warp_ocsort_store(s, A, self._xyah)

    def _births(self, s: TrackStore, dets: Detections, births: IntArray) -> TrackStore:
        unc = self.config.uncertainty
        covs = None if dets.covariances is None else dets.covariances[births]
        bboxes = dets.boxes[births]
        if unc.births_from_relaxed_boxes and covs is not None:
            bboxes = self._k.relaxed(bboxes, covs, unc.ellipse_prob)
        R0 = None
        if self._xyah:
            z = self._to_z(bboxes)
            if unc.measurement_noise in ("jacobian", "released") and covs is not None:
                R0 = self._k.det_noise(bboxes, covs, "cxcyah", unc.measurement_noise)
            return self._born(s, dets, births, covs, z, self.motion_xyah.initiate(z, R0))
        if unc.measurement_noise in ("jacobian", "released") and covs is not None:
            R0 = self._k.det_noise(bboxes, covs, "cxcysr", unc.measurement_noise)
        z = _np_track.xyxy_to_z(bboxes)
        init = self.motion.initiate(z, R0)
        if unc.measurement_noise == "scaled" and self._ratio is not None:
            init.cov[:, :4, :4] *= noise_factor(self._ratio[births])[:, None, None]
        return self._born(s, dets, births, covs, z, init)

    def _born(
        self, s: TrackStore, dets: Detections, births: IntArray, covs: FloatArray | None,
        z: FloatArray, init: Gaussian,
    ) -> TrackStore:
        """Build the new rows for detection rows `births` with initial states `init`."""
        nb = len(births)
        born = TrackStore.zeros(s._layout, nb)
        born["id"] = np.arange(self._next_id, self._next_id + nb, dtype=np.int64)
        born["mean"] = init.mean
        born["cov"] = init.cov
        born["last_obs"] = -1.0
        if covs is not None:
            born["obs_cov"] = covs
        born["label"] = dets.labels[births]
        born["ring_obs"] = -1.0
        born["ring_age"] = -(10**9)
        born["last_z"] = z
        born["det_index"] = births
        self._next_id += nb
        return born

    def _output(self, s: TrackStore) -> Tracks:
        cfg = self.config
        show = (s.time_since_update < 1) & ~s.tentative & (
            (s.hit_streak >= cfg.min_hits) | (self.frame_count <= cfg.min_hits)
        )
        rows = np.flatnonzero(show)[::-1]
        last = s.last_obs[rows]
        boxes = last[:, :4].copy()
        no_obs = last.sum(axis=1) < 0
        if no_obs.any():
            boxes[no_obs] = self._to_boxes(s.mean[rows[no_obs]])
        return Tracks._trusted(
            ids=s.id[rows],
            boxes=boxes,
            covariances=self._box_cov(s, rows),
            scores=last[:, 4].copy(),
            labels=s.label[rows],
            detection_index=s.det_index[rows],
        )


def _nsa_factor(dets: Detections, idx: IntArray) -> FloatArray:
    """``(1 - score)^2`` (K, 1, 1) of detections `idx`: StrongSORT's NSA scaling of R."""
    factor: FloatArray = np.square(1.0 - dets.scores.take(idx))[:, None, None]
    return factor

"""OC-SORT (Cao et al., CVPR 2023) with the UncertaintyTrack extensions.

Follows noahcao/OC_SORT ``trackers/ocsort_tracker/ocsort.py``, ``association.py`` and
``kalmanfilter.py`` (MIT, (c) 2022 Jinkun Cao) at commit 8462e7e. Changes: explicit frozen
config, all tracks held as arrays and predicted/updated in batches, observation-centric
re-update (ORU) replayed from a saved Gaussian instead of a copied object ``__dict__``,
per-detection measurement noise, optional class-aware association and frame gaps, and
the extensions of SPEC section 7. With ``UncertaintyConfig()`` the output equals the
reference frame by frame (``tests/trackers/test_ocsort_parity.py``).

Reference details reproduced on purpose: the one-to-one shortcut of the first
association, matches with ``IoU < iou_threshold`` dropped after solving, the order in
which unmatched detections start tracks, ORU applying the new observation twice (as the
last virtual observation and then for real), and the output rules (reversed creation
order, last observation as box, KF state for tracks born this frame).
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_trusted, _jac_to_xyxy
from ..config import OCSORTConfig
from ..detections import Detections
from ..kalman import Gaussian, SORTMotionModel, detection_measurement_noise, mahalanobis_sq, project
from ..matching import hungarian
from ..tracks import Tracks
from ._common import check_frame, ellipse_keep, positive_size, relaxation_match
from ._store import TrackStore

__all__ = ["OCSORT"]

#: Added to the norm of a displacement before normalising it (reference literal).
DIRECTION_EPS = 1e-6


def _spec(delta_t: int) -> dict[str, tuple[tuple[int, ...], object]]:
    return {
        "id": ((), np.int64),
        "mean": ((7,), np.float64),
        "cov": ((7, 7), np.float64),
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
        "last_z": ((4,), np.float64),  # last observation in [cx, cy, s, r]
        "observed": ((), np.bool_),
        "frozen": ((), np.bool_),
        "saved_mean": ((7,), np.float64),
        "saved_cov": ((7, 7), np.float64),
        "saved_offset": ((), np.int64),  # frames from the last observation to the saved prior
        "det_index": ((), np.int64),
    }


def _xyxy_to_z(b: FloatArray) -> FloatArray:
    """``convert_bbox_to_z``: [cx, cy, s, r] from xyxy (reference rounding)."""
    w = b[:, 2] - b[:, 0]
    h = b[:, 3] - b[:, 1]
    x = b[:, 0] + w / 2.0
    y = b[:, 1] + h / 2.0
    return np.stack([x, y, w * h, w / h], axis=1)


def _x_to_xyxy(mean: FloatArray) -> FloatArray:
    """``convert_x_to_bbox``: w = sqrt(s r), h = s / w; NaN where s r < 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.sqrt(mean[:, 2] * mean[:, 3])
        h = mean[:, 2] / w
    return np.stack(
        [mean[:, 0] - w / 2.0, mean[:, 1] - h / 2.0, mean[:, 0] + w / 2.0, mean[:, 1] + h / 2.0],
        axis=1,
    )


def _direction(from_boxes: FloatArray, to_boxes: FloatArray) -> FloatArray:
    """``speed_direction``: unit (dy, dx) between box centres, row by row."""
    cx1 = (from_boxes[:, 0] + from_boxes[:, 2]) / 2.0
    cy1 = (from_boxes[:, 1] + from_boxes[:, 3]) / 2.0
    cx2 = (to_boxes[:, 0] + to_boxes[:, 2]) / 2.0
    cy2 = (to_boxes[:, 1] + to_boxes[:, 3]) / 2.0
    dy, dx = cy2 - cy1, cx2 - cx1
    norm = np.sqrt(dy**2 + dx**2) + DIRECTION_EPS
    return np.stack([dy, dx], axis=1) / norm[:, None]


def _setdiff_keep_order(a: IntArray, remove: IntArray) -> IntArray:
    return a[~np.isin(a, remove)]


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
        self.motion = SORTMotionModel()
        self.reset()

    def reset(self) -> None:
        """Forget every track; ids restart at 1 and the frame counter at 0."""
        self._store = TrackStore.empty_like(_spec(self.config.delta_t))
        self._next_id = 1
        self.frame_count = 0

    @property
    def num_tracks(self) -> int:
        """Live tracks."""
        return len(self._store)

    # ------------------------------------------------------------------ Kalman helpers
    def _fixed_R(self, n: int) -> FloatArray:
        return np.broadcast_to(self.motion.R, (n, 4, 4)).copy()

    def _det_R(self, dets: Detections, idx: IntArray) -> FloatArray:
        mode = self.config.uncertainty.measurement_noise
        if mode == "fixed" or dets.covariances is None or len(idx) == 0:
            return self._fixed_R(len(idx))
        return detection_measurement_noise(
            dets.boxes[idx], dets.covariances[idx], fmt="cxcysr", mode=mode
        )

    def _observe(
        self, s: TrackStore, rows: IntArray, dets: Detections, idx: IntArray, boxes5: FloatArray
    ) -> None:
        """``KalmanBoxTracker.update(bbox)`` for matched rows (in place on the store arrays)."""
        if len(rows) == 0:
            return
        dt = self.config.delta_t
        age = s.age[rows]
        # Velocity direction from the observation delta_t steps back (or the closest newer one).
        prev = s.last_obs[rows].copy()
        found = np.zeros(len(rows), dtype=bool)
        for k in range(dt, 0, -1):
            slot = (age - k) % dt
            hit = ~found & (s.ring_age[rows, slot] == age - k)
            prev[hit] = s.ring_obs[rows[hit], slot[hit]]
            found |= hit
        has_prev = s.last_obs[rows].sum(axis=1) >= 0
        vel = _direction(prev[:, :4], boxes5[:, :4])
        s.velocity[rows[has_prev]] = vel[has_prev]
        s.has_velocity[rows[has_prev]] = True
        s.last_obs[rows] = boxes5
        s.obs_cov[rows] = 0.0 if dets.covariances is None else dets.covariances[idx]
        gaps = s.time_since_update[rows].copy()
        slot_now = age % dt
        s.ring_obs[rows, slot_now] = boxes5
        s.ring_age[rows, slot_now] = age
        s.time_since_update[rows] = 0
        s.hits[rows] += 1
        s.hit_streak[rows] += 1
        s.det_index[rows] = idx
        z = _xyxy_to_z(boxes5[:, :4])
        R = self._det_R(dets, idx)
        # ORU: tracks re-found after a gap replay a linear virtual trajectory first.
        oru = ~s.observed[rows] & s.frozen[rows]
        if oru.any():
            self._replay(s, rows[oru], z[oru], gaps[oru])
        g = self.motion.update(Gaussian(s.mean[rows], s.cov[rows]), z, R)
        s.mean[rows] = g.mean
        s.cov[rows] = g.cov
        s.observed[rows] = True
        s.last_z[rows] = z

    def _replay(self, s: TrackStore, rows: IntArray, z2: FloatArray, gaps_int: IntArray) -> None:
        """Observation-centric re-update along a constant-velocity virtual path.

        `gaps_int` (K,) are the frames between the last observation and `z2` (K, 4).
        """
        z1 = s.last_z[rows]
        gaps = gaps_int.astype(np.float64)
        offset = s.saved_offset[rows]
        w1, h1 = np.sqrt(z1[:, 2] * z1[:, 3]), np.sqrt(z1[:, 2] / z1[:, 3])
        w2, h2 = np.sqrt(z2[:, 2] * z2[:, 3]), np.sqrt(z2[:, 2] / z2[:, 3])
        d = np.stack(
            [
                (z2[:, 0] - z1[:, 0]) / gaps,
                (z2[:, 1] - z1[:, 1]) / gaps,
                (w2 - w1) / gaps,
                (h2 - h1) / gaps,
            ],
            axis=1,
        )
        mean = s.saved_mean[rows].copy()
        cov = s.saved_cov[rows].copy()
        R = self._fixed_R(len(rows))
        F, Q, H = self.motion.F, self.motion.Q, self.motion.H
        from ..kalman import predict as kf_predict
        from ..kalman import update as kf_update

        # Step i (from offset-1 to gap-1) observes the virtual box of frame t0 + i + 1.
        max_gap = int(gaps.max())
        gaps = gaps.astype(np.int64)
        for i in range(int(offset.min()) - 1, max_gap):
            active = (i >= offset - 1) & (i < gaps)
            if not active.any():
                continue
            a = np.flatnonzero(active)
            x = z1[a, 0] + (i + 1) * d[a, 0]
            y = z1[a, 1] + (i + 1) * d[a, 1]
            w = w1[a] + (i + 1) * d[a, 2]
            h = h1[a] + (i + 1) * d[a, 3]
            zv = np.stack([x, y, w * h, w / h], axis=1)
            g = kf_update(Gaussian(mean[a], cov[a]), zv, R[a], H)
            mean[a], cov[a] = g.mean, g.cov
            more = a[i < gaps[a] - 1]
            if len(more):
                g = kf_predict(Gaussian(mean[more], cov[more]), F, Q)
                mean[more], cov[more] = g.mean, g.cov
        s.mean[rows] = mean
        s.cov[rows] = cov
        s.frozen[rows] = False

    def _miss(self, s: TrackStore, rows: IntArray) -> None:
        """``kf.update(None)``: freeze the prior of the first missed frame for ORU."""
        if len(rows) == 0:
            return
        first = s.observed[rows]
        f = rows[first]
        s.saved_mean[f] = s.mean[f]
        s.saved_cov[f] = s.cov[f]
        s.saved_offset[f] = s.time_since_update[f]
        s.frozen[f] = True
        s.observed[rows] = False

    # ------------------------------------------------------------------ association
    def _first_association(
        self,
        det_boxes5: FloatArray,
        trk_boxes: FloatArray,
        s: TrackStore,
        dets: Detections,
        det_idx: IntArray,
    ) -> tuple[IntArray, IntArray, IntArray]:
        """``associate``: IoU + velocity-direction consistency; returns (D, T)-indexed lists."""
        cfg = self.config
        D, T = len(det_boxes5), len(trk_boxes)
        if T == 0:
            return np.zeros((0, 2), dtype=np.int64), np.arange(D), np.zeros(0, dtype=np.int64)
        age = s.age
        # k_previous_obs: the observation delta_t steps back, else the closest newer one, else last.
        prev = np.where(s.hits[:, None] > 0, s.last_obs, -1.0)
        found = np.zeros(T, dtype=bool)
        for k in range(cfg.delta_t, 0, -1):
            slot = (age - k) % cfg.delta_t
            hit = ~found & (s.ring_age[np.arange(T), slot] == age - k)
            prev[hit] = s.ring_obs[np.flatnonzero(hit), slot[hit]]
            found |= hit
        cx1 = (det_boxes5[:, 0] + det_boxes5[:, 2]) / 2.0
        cy1 = (det_boxes5[:, 1] + det_boxes5[:, 3]) / 2.0
        cx2 = ((prev[:, 0] + prev[:, 2]) / 2.0)[:, None]
        cy2 = ((prev[:, 1] + prev[:, 3]) / 2.0)[:, None]
        dx = cx1[None, :] - cx2
        dy = cy1[None, :] - cy2
        norm = np.sqrt(dx**2 + dy**2) + DIRECTION_EPS
        X, Y = dx / norm, dy / norm  # (T, D)
        vel = np.where(s.has_velocity[:, None], s.velocity, 0.0)
        cos = np.clip(vel[:, 1][:, None] * X + vel[:, 0][:, None] * Y, -1.0, 1.0)
        diff_angle = (np.pi / 2.0 - np.abs(np.arccos(cos))) / np.pi
        valid = (prev[:, 4] >= 0).astype(np.float64)[:, None]
        angle_cost = ((valid * diff_angle) * cfg.inertia).T * det_boxes5[:, 4][:, None]  # (D, T)
        iou = _iou_trusted(
            det_boxes5[:, :4], trk_boxes
        )  # (D, T), rows = detections as the reference
        allowed = self._allowed(s, dets, det_idx, trk_rows=np.arange(T))
        if allowed is not None:
            iou = np.where(allowed, iou, 0.0)
            angle_cost = np.where(allowed, angle_cost, 0.0)
        if D == 0:
            return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), np.arange(T)
        a = iou > cfg.iou_threshold
        if a.sum(1).max() == 1 and a.sum(0).max() == 1:
            matched = np.argwhere(a).astype(np.int64)
        else:
            # Rows are detections here, as in the reference (lap breaks ties by row order).
            matched = hungarian(-(iou + angle_cost), solver=cfg.solver).pairs
        um_d = np.setdiff1d(np.arange(D), matched[:, 0])
        um_t = np.setdiff1d(np.arange(T), matched[:, 1])
        low = iou[matched[:, 0], matched[:, 1]] < cfg.iou_threshold
        um_d = np.concatenate([um_d, matched[low, 0]]).astype(np.int64)
        um_t = np.concatenate([um_t, matched[low, 1]]).astype(np.int64)
        return matched[~low], um_d, um_t

    def _allowed(
        self, s: TrackStore, dets: Detections, det_idx: IntArray, trk_rows: IntArray
    ) -> BoolArray | None:
        """(D, T) mask of pairs allowed by the class and Mahalanobis options, or None."""
        cfg = self.config
        mask = None
        if cfg.class_aware:
            mask = dets.labels[det_idx][:, None] == s.label[trk_rows][None, :]
        gate = cfg.uncertainty.mahalanobis_gate
        if gate is not None and len(det_idx) and len(trk_rows):
            proj = project(Gaussian(s.mean[trk_rows], s.cov[trk_rows]), self.motion.H)
            z = _xyxy_to_z(dets.boxes[det_idx])
            R = self._det_R(dets, det_idx)
            if cfg.uncertainty.measurement_noise == "fixed" and dets.covariances is not None:
                R = detection_measurement_noise(
                    dets.boxes[det_idx], dets.covariances[det_idx], fmt="cxcysr"
                )
            g = (mahalanobis_sq(proj, z, R) <= gate).T
            mask = g if mask is None else (mask & g)
        return mask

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
        """
        thr = self.config.iou_threshold
        iou = _iou_trusted(left_boxes, trk_boxes)
        allowed = self._allowed(s, dets, det_idx, trk_rows)
        if allowed is not None:
            iou = np.where(allowed, iou, 0.0)
        if iou.size == 0 or not iou.max() > thr:
            return np.zeros((0, 2), dtype=np.int64), False
        pairs = hungarian(-iou, solver=self.config.solver).pairs
        return pairs[iou[pairs[:, 0], pairs[:, 1]] >= thr], True

    # ------------------------------------------------------------------ main entry
    def update(self, detections: Detections, *, frame_gap: int = 1) -> Tracks:
        """Advance one frame.

        Parameters
        ----------
        detections : Detections
            This frame's detections (N may be 0), xyxy pixels.
        frame_gap : int, keyword-only
            Frames elapsed since the previous call: tracks are predicted through the
            skipped frames and ``time_since_update``/``max_age`` count frames.

        Returns
        -------
        Tracks
            Tracks output by OC-SORT's rules, in the reference's (reversed creation) order.
        """
        dets = check_frame(detections, frame_gap)
        cfg = self.config
        unc = cfg.uncertainty
        gap = int(frame_gap)
        self.frame_count += gap
        boxes, scores = dets.boxes, dets.scores
        valid = positive_size(boxes)
        high = np.flatnonzero(valid & (scores > cfg.det_threshold))
        second = np.flatnonzero(
            valid & (scores > cfg.low_score_threshold) & (scores < cfg.det_threshold)
        )
        high = ellipse_keep(dets, high, unc.tau1, unc)
        second = ellipse_keep(dets, second, unc.tau1, unc)
        boxes5 = np.column_stack([boxes, scores])

        s = TrackStore({k: s_arr.copy() for k, s_arr in self._store._arrays.items()})
        s["det_index"] = np.full(len(s), -1, dtype=np.int64)
        # Predict every track (with the reference's non-negative area clamp).
        if len(s):
            for _ in range(gap):
                clamp = (s.mean[:, 6] + s.mean[:, 2]) <= 0
                s.mean[clamp, 6] = 0.0
                g = self.motion.predict(Gaussian(s.mean, s.cov))
                s["mean"], s["cov"] = g.mean, g.cov
            s.age[:] += gap
            s.hit_streak[s.time_since_update > 0] = 0
            s.time_since_update[:] += gap
            pred = _x_to_xyxy(s.mean)
            ok = ~np.isnan(pred).any(axis=1)
            if not ok.all():
                s = s.take(ok)
                pred = pred[ok]
        else:
            pred = np.zeros((0, 4))

        matched, um_d, um_t = self._first_association(boxes5[high], pred, s, dets, high)
        self._observe(s, matched[:, 1], dets, high[matched[:, 0]], boxes5[high[matched[:, 0]]])

        if cfg.use_byte and len(second) and len(um_t):
            pairs, solved = self._iou_rematch(boxes5[second, :4], pred[um_t], s, dets, second, um_t)
            if solved:
                rows = um_t[pairs[:, 1]]
                self._observe(s, rows, dets, second[pairs[:, 0]], boxes5[second[pairs[:, 0]]])
                um_t = np.setdiff1d(um_t, rows)
                second = second[~np.isin(np.arange(len(second)), pairs[:, 0])]

        if len(um_d) and len(um_t):
            left = high[um_d]
            # OCR: last observations of the unmatched tracks (unchanged by this frame's updates)
            pairs, solved = self._iou_rematch(
                boxes5[left, :4], s.last_obs[um_t, :4], s, dets, left, um_t
            )
            if solved:
                rows = um_t[pairs[:, 1]]
                self._observe(s, rows, dets, left[pairs[:, 0]], boxes5[left[pairs[:, 0]]])
                um_d = np.setdiff1d(um_d, um_d[pairs[:, 0]])
                um_t = np.setdiff1d(um_t, rows)

        # UncertaintyTrack: tau2, then relaxation between what is left.
        rem = high[um_d]
        keep = ellipse_keep(dets, rem, unc.tau2, unc)
        um_d = um_d[np.isin(rem, keep)]
        if unc.relaxation and len(um_t):
            cand = high[um_d]
            extra = (
                ellipse_keep(dets, second, unc.tau2, unc)
                if cfg.use_byte
                else np.zeros(0, dtype=np.int64)
            )
            cand_all = np.concatenate([cand, extra]).astype(np.int64)
            has_obs = s.hits[um_t] > 0
            trk = um_t[has_obs]
            if len(cand_all) and len(trk):
                m = relaxation_match(
                    s.last_obs[trk, :4],
                    s.obs_cov[trk],
                    dets,
                    cand_all,
                    unc,
                    track_labels=s.label[trk] if cfg.class_aware else None,
                    solver=cfg.solver,
                )
                rows = trk[m[:, 0]]
                cols = cand_all[m[:, 1]]
                self._observe(s, rows, dets, cols, boxes5[cols])
                um_t = _setdiff_keep_order(um_t, rows)
                um_d = um_d[~np.isin(high[um_d], cols)]

        self._miss(s, um_t)

        # Births, in the reference's order of unmatched detections.
        births = high[um_d]
        nb = len(births)
        bboxes = boxes[births]
        if unc.births_from_relaxed_boxes and dets.covariances is not None and nb:
            from ..ellipse import relax_boxes

            bboxes = relax_boxes(bboxes, dets.covariances[births], prob=unc.ellipse_prob)
        R0 = None
        if unc.measurement_noise != "fixed" and dets.covariances is not None and nb:
            R0 = detection_measurement_noise(
                bboxes, dets.covariances[births], fmt="cxcysr", mode=unc.measurement_noise
            )
        init = self.motion.initiate(_xyxy_to_z(bboxes), R0)
        dt = cfg.delta_t
        born = TrackStore(
            {
                "id": np.arange(self._next_id, self._next_id + nb, dtype=np.int64),
                "mean": init.mean,
                "cov": init.cov,
                "age": np.zeros(nb, dtype=np.int64),
                "hits": np.zeros(nb, dtype=np.int64),
                "hit_streak": np.zeros(nb, dtype=np.int64),
                "time_since_update": np.zeros(nb, dtype=np.int64),
                "last_obs": np.full((nb, 5), -1.0),
                "obs_cov": np.zeros((nb, 4, 4))
                if dets.covariances is None
                else dets.covariances[births].copy(),
                "label": dets.labels[births].copy(),
                "velocity": np.zeros((nb, 2)),
                "has_velocity": np.zeros(nb, dtype=bool),
                "ring_obs": np.full((nb, dt, 5), -1.0),
                "ring_age": np.full((nb, dt), -(10**9), dtype=np.int64),
                "last_z": _xyxy_to_z(bboxes),
                "observed": np.zeros(nb, dtype=bool),
                "frozen": np.zeros(nb, dtype=bool),
                "saved_mean": np.zeros((nb, 7)),
                "saved_cov": np.zeros((nb, 7, 7)),
                "saved_offset": np.zeros(nb, dtype=np.int64),
                "det_index": births.astype(np.int64),
            }
        )
        self._next_id += nb
        s = s.concat(born)

        out = self._output(s)
        alive = np.asarray(s.time_since_update <= cfg.effective_max_age, dtype=bool)
        self._store = s.take(alive)
        return out

    def _output(self, s: TrackStore) -> Tracks:
        cfg = self.config
        show = (s.time_since_update < 1) & (
            (s.hit_streak >= cfg.min_hits) | (self.frame_count <= cfg.min_hits)
        )
        rows = np.flatnonzero(show)[::-1]
        no_obs = s.last_obs[rows].sum(axis=1) < 0
        boxes = s.last_obs[rows, :4].copy()
        boxes[no_obs] = _x_to_xyxy(s.mean[rows[no_obs]])
        mean = s.mean[rows]
        # state covariance mapped to xyxy (s and r clamped positive for the Jacobian)
        z = mean[:, :4].copy()
        z[:, 2:] = np.maximum(z[:, 2:], 1e-12)
        J = _jac_to_xyxy(z, "cxcysr")
        covs = J @ s.cov[rows][:, :4, :4] @ J.swapaxes(1, 2)
        return Tracks(
            ids=s.id[rows].copy(),
            boxes=boxes,
            covariances=0.5 * (covs + covs.swapaxes(1, 2)),
            scores=s.last_obs[rows, 4].copy(),
            labels=s.label[rows].copy(),
            detection_index=s.det_index[rows].copy(),
        )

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
on those (:mod:`._assign`); every matched track of a frame is observed in one batched
Kalman update (:mod:`._fastkf`); the uncertainty kernels skip repeated validation.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _jac_to_xyxy
from ..config import OCSORTConfig
from ..detections import Detections
from ..kalman import Gaussian, SORTMotionModel, mahalanobis_sq, project
from ..tracks import Tracks
from . import _assign
from ._assign import assign_max_weight, best_solver, iou_dense, iou_pairs, solve_full
from ._common import check_frame, det_noise, ellipse_masks, relaxation_match, relaxed
from ._fastkf import predict_cv, update_h
from ._store import TrackStore

__all__ = ["OCSORT"]

#: Added to the norm of a displacement before normalising it (reference literal).
DIRECTION_EPS = 1e-6
_EMPTY_INT = np.zeros(0, dtype=np.int64)
_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)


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
    out = np.empty((len(b), 4))
    out[:, 0] = b[:, 0] + w / 2.0
    out[:, 1] = b[:, 1] + h / 2.0
    out[:, 2] = w * h
    out[:, 3] = w / h
    return out


def _x_to_xyxy(mean: FloatArray) -> FloatArray:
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


def _direction(from_boxes: FloatArray, to_boxes: FloatArray) -> FloatArray:
    """``speed_direction``: unit (dy, dx) between box centres, row by row."""
    cx1 = (from_boxes[:, 0] + from_boxes[:, 2]) / 2.0
    cy1 = (from_boxes[:, 1] + from_boxes[:, 3]) / 2.0
    cx2 = (to_boxes[:, 0] + to_boxes[:, 2]) / 2.0
    cy2 = (to_boxes[:, 1] + to_boxes[:, 3]) / 2.0
    dy, dx = cy2 - cy1, cx2 - cx1
    norm = np.sqrt(dy**2 + dx**2) + DIRECTION_EPS
    return np.stack([dy, dx], axis=1) / norm[:, None]


def _mask(n: int, idx: IntArray) -> BoolArray:
    m = np.zeros(n, dtype=bool)
    m[idx] = True
    return m


def _previous_obs(s: TrackStore, rows: IntArray | None, delta_t: int) -> FloatArray:
    """Return ``k_previous_obs`` (K, 5) of `rows` (None = every row).

    The observation ``delta_t`` frames back, else the closest newer one, else the last
    one (-1s for tracks never observed).
    """
    last = s.last_obs if rows is None else s.last_obs[rows]
    ring_age = s.ring_age if rows is None else s.ring_age[rows]
    age = s.age if rows is None else s.age[rows]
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
        prev[rows_f] = s.ring_obs[ring_rows, slot[rows_f, first]]
    return prev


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
        self._q_diag = np.asarray(self.motion.process_noise_diag, dtype=np.float64)
        self._solver = best_solver(self.config.solver)
        self.reset()

    def reset(self) -> None:
        """Forget every track; ids restart at 1 and the frame counter at 0."""
        self._store = TrackStore.empty_like(_spec(self.config.delta_t))
        self._next_id = 1
        self.frame_count = 0
        self._prev_all: tuple[TrackStore, FloatArray] | None = None

    @property
    def num_tracks(self) -> int:
        """Live tracks."""
        return len(self._store)

    # ------------------------------------------------------------------ Kalman helpers
    def _fixed_R(self, n: int) -> FloatArray:
        R = np.zeros((n, 4, 4))
        R.reshape(n, 16)[:, ::5] = self.motion.measurement_noise_diag
        return R

    def _det_R(self, dets: Detections, idx: IntArray) -> FloatArray:
        mode = self.config.uncertainty.measurement_noise
        if mode == "fixed" or dets.covariances is None or len(idx) == 0:
            return self._fixed_R(len(idx))
        return det_noise(dets.boxes[idx], dets.covariances[idx], "cxcysr", mode)

    def _observe(self, s: TrackStore, rows: IntArray, dets: Detections, idx: IntArray) -> None:
        """``KalmanBoxTracker.update(bbox)`` for matched rows (in place on the store arrays)."""
        if len(rows) == 0:
            return
        dt = self.config.delta_t
        boxes5 = np.empty((len(idx), 5))
        boxes5[:, :4] = dets.boxes[idx]
        boxes5[:, 4] = dets.scores[idx]
        age = s.age[rows]
        # Velocity direction from the observation delta_t steps back (or the closest newer one).
        cached = self._prev_all
        prev = cached[1][rows] if cached is not None and cached[0] is s else (
            _previous_obs(s, rows, dt)
        )
        has_prev = s.last_obs[rows].sum(axis=1) >= 0
        if has_prev.any():
            vel = _direction(prev[has_prev, :4], boxes5[has_prev, :4])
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
        z = _xyxy_to_z(boxes5[:, :4])
        R = self._det_R(dets, idx)
        # ORU: tracks re-found after a gap replay a linear virtual trajectory first.
        oru = ~s.observed[rows] & s.frozen[rows]
        if oru.any():
            self._replay(s, rows[oru], z[oru], gaps[oru])
        mean, cov = update_h(s.mean[rows], s.cov[rows], z, R)
        s.mean[rows] = mean
        s.cov[rows] = cov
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
        mean = s.saved_mean[rows]
        cov = s.saved_cov[rows]
        R = self._fixed_R(len(rows))
        # Step i (from offset-1 to gap-1) observes the virtual box of frame t0 + i + 1.
        max_gap = int(gaps.max())
        gaps_i = gaps_int.astype(np.int64)
        if (offset == offset[0]).all():
            # Rows sorted by gap: the rows still replaying at step i are a suffix, so each
            # step works on slices of the sorted arrays (views; no gathering).
            order = np.argsort(gaps_i, kind="stable")
            g, zs, ds, ws, hs = gaps_i[order], z1[order], d[order], w1[order], h1[order]
            ms, cs, Rs = mean[order], cov[order], R[order]
            # Every step's virtual observations at once (the same elementwise arithmetic
            # as step by step), and the first row still replaying at each step.
            first = int(offset[0]) - 1
            steps_i = np.arange(first, max_gap)
            starts = np.searchsorted(g, np.arange(first, max_gap + 1), "right").tolist()
            step = (steps_i + 1).astype(np.float64)[:, None]
            w = ws[None, :] + step * ds[None, :, 2]
            h = hs[None, :] + step * ds[None, :, 3]
            zv = np.empty((len(steps_i), len(rows), 4))
            zv[:, :, 0] = zs[None, :, 0] + step * ds[None, :, 0]
            zv[:, :, 1] = zs[None, :, 1] + step * ds[None, :, 1]
            zv[:, :, 2] = w * h
            with np.errstate(divide="ignore", invalid="ignore"):  # rows past their gap
                np.divide(w, h, out=zv[:, :, 3])
            n_rows = len(g)
            for j in range(len(steps_i)):
                a = starts[j]  # first row with gap > i
                ms[a:], cs[a:] = update_h(ms[a:], cs[a:], zv[j, a:], Rs[a:])
                b = starts[j + 1]  # rows that go on predicting
                if b < n_rows:
                    predict_cv(ms[b:], cs[b:], 3, self._q_diag)
            mean[order] = ms
            cov[order] = cs
        else:
            for i in range(int(offset.min()) - 1, max_gap):
                active = (i >= offset - 1) & (i < gaps_i)
                if not active.any():
                    continue
                a_idx = np.flatnonzero(active)
                x = z1[a_idx, 0] + (i + 1) * d[a_idx, 0]
                y = z1[a_idx, 1] + (i + 1) * d[a_idx, 1]
                w = w1[a_idx] + (i + 1) * d[a_idx, 2]
                h = h1[a_idx] + (i + 1) * d[a_idx, 3]
                zi = np.stack([x, y, w * h, w / h], axis=1)
                mean[a_idx], cov[a_idx] = update_h(mean[a_idx], cov[a_idx], zi, R[a_idx])
                more = a_idx[i < gaps_i[a_idx] - 1]
                if len(more):
                    pm, pc = mean[more], cov[more]
                    predict_cv(pm, pc, 3, self._q_diag)
                    mean[more], cov[more] = pm, pc
        s.mean[rows] = mean
        s.cov[rows] = cov
        s.frozen[rows] = False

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
        self, s: TrackStore, dets: Detections, det_idx: IntArray, trk_boxes: FloatArray
    ) -> tuple[IntArray, IntArray, IntArray]:
        """``associate``: IoU + velocity-direction consistency; returns (D, T)-indexed lists."""
        cfg = self.config
        D, T = len(det_idx), len(trk_boxes)
        if T == 0:
            return _EMPTY_PAIRS, np.arange(D), _EMPTY_INT
        if D == 0:
            return _EMPTY_PAIRS, _EMPTY_INT, np.arange(T)
        cost, iou, prev_all = _first_round_cost(
            s, dets.boxes[det_idx], dets.scores[det_idx], trk_boxes, cfg.delta_t, cfg.inertia
        )
        # The observation history does not change before _observe: reuse it there.
        self._prev_all = (s, prev_all)
        allowed = self._allowed(s, dets, det_idx, None)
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
            mean = s.mean if trk_rows is None else s.mean[trk_rows]
            cov = s.cov if trk_rows is None else s.cov[trk_rows]
            proj = project(Gaussian(mean, cov), self.motion.H)
            z = _xyxy_to_z(dets.boxes[det_idx])
            if dets.covariances is not None:
                mode = cfg.uncertainty.measurement_noise
                R = det_noise(dets.boxes[det_idx], dets.covariances[det_idx], "cxcysr",
                              "jacobian" if mode == "fixed" else mode)
            else:
                R = self._fixed_R(len(det_idx))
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
        The full assignment of ``-IoU`` pairs the same overlapping boxes as the maximum-IoU
        matching of the overlapping pairs, which is what large frames solve.
        """
        thr = self.config.iou_threshold
        n_l, n_t = len(left_boxes), len(trk_boxes)
        allowed = self._allowed(s, dets, det_idx, trk_rows)
        gate = self.config.uncertainty.mahalanobis_gate
        if n_l * n_t > _assign.SPARSE_MIN_CELLS and gate is None:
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
        iou_m = iou_dense(left_boxes, trk_boxes, 0.0)
        if allowed is not None:
            iou_m = np.where(allowed, iou_m, 0.0)
        if iou_m.size == 0 or not iou_m.max() > thr:
            return _EMPTY_PAIRS, False
        pairs = solve_full(-iou_m, self._solver)
        return pairs[iou_m[pairs[:, 0], pairs[:, 1]] >= thr], True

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
        self._prev_all = None
        boxes, scores = dets.boxes, dets.scores
        valid = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        high_m = valid & (scores > cfg.det_threshold)
        second_m = valid & (scores > cfg.low_score_threshold) & (scores < cfg.det_threshold)
        keep1, keep2 = ellipse_masks(dets, unc)
        if keep1 is not None:
            high_m &= keep1
            second_m &= keep1
        high = np.flatnonzero(high_m)
        second = np.flatnonzero(second_m)

        s = self._store
        s["det_index"] = -1
        # Predict every track (with the reference's non-negative area clamp).
        if len(s):
            mean = s.mean
            for _ in range(gap):
                mean[(mean[:, 6] + mean[:, 2]) <= 0, 6] = 0.0
                predict_cv(mean, s.cov, 3, self._q_diag)
            s.age[:] += gap
            s.hit_streak[s.time_since_update > 0] = 0
            s.time_since_update[:] += gap
            pred = _x_to_xyxy(mean)
            ok = ~np.isnan(pred).any(axis=1)
            if not ok.all():
                s = s.take(ok)
                pred = pred[ok]
        else:
            pred = np.zeros((0, 4))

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

        # UncertaintyTrack: tau2, then relaxation between what is left.
        if keep2 is not None:
            um_d = um_d[keep2[high[um_d]]]
        if unc.relaxation and len(um_t):
            extra = second[keep2[second]] if (cfg.use_byte and keep2 is not None) else (
                second if cfg.use_byte else _EMPTY_INT
            )
            cand_all = np.concatenate([high[um_d], extra])
            trk = um_t[s.hits[um_t] > 0]
            if len(cand_all) and len(trk):
                m = relaxation_match(
                    s.last_obs[trk, :4],
                    s.obs_cov[trk],
                    dets,
                    cand_all,
                    unc,
                    track_labels=s.label[trk] if cfg.class_aware else None,
                    solver=self._solver,
                )
                rows = trk[m[:, 0]]
                cols = cand_all[m[:, 1]]
                obs_rows.append(rows)
                obs_dets.append(cols)
                um_t = um_t[~_mask(len(s), rows)[um_t]]
                um_d = um_d[~_mask(len(dets), cols)[high[um_d]]]

        # Every match of the frame in one batch (the stages matched disjoint tracks).
        self._observe(s, np.concatenate(obs_rows), dets, np.concatenate(obs_dets))
        self._miss(s, um_t)

        # Births, in the reference's order of unmatched detections.
        births = high[um_d]
        if len(births):
            s = s.concat(self._births(s, dets, births))

        out = self._output(s)
        alive = s.time_since_update <= cfg.effective_max_age
        self._store = s if alive.all() else s.take(alive)
        return out

    def _births(self, s: TrackStore, dets: Detections, births: IntArray) -> TrackStore:
        unc = self.config.uncertainty
        nb = len(births)
        covs = None if dets.covariances is None else dets.covariances[births]
        bboxes = dets.boxes[births]
        if unc.births_from_relaxed_boxes and covs is not None:
            bboxes = relaxed(bboxes, covs, unc.ellipse_prob)
        R0 = None
        if unc.measurement_noise != "fixed" and covs is not None:
            R0 = det_noise(bboxes, covs, "cxcysr", unc.measurement_noise)
        z = _xyxy_to_z(bboxes)
        init = self.motion.initiate(z, R0)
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
        show = (s.time_since_update < 1) & (
            (s.hit_streak >= cfg.min_hits) | (self.frame_count <= cfg.min_hits)
        )
        rows = np.flatnonzero(show)[::-1]
        last = s.last_obs[rows]
        boxes = last[:, :4].copy()
        no_obs = last.sum(axis=1) < 0
        mean = s.mean[rows]
        if no_obs.any():
            boxes[no_obs] = _x_to_xyxy(mean[no_obs])
        # state covariance mapped to xyxy (s and r clamped positive for the Jacobian)
        z = mean[:, :4].copy()
        z[:, 2:] = np.maximum(z[:, 2:], 1e-12)
        J = _jac_to_xyxy(z, "cxcysr")
        covs = J @ s.cov[rows, :4, :4] @ J.swapaxes(1, 2)
        return Tracks(
            ids=s.id[rows],
            boxes=boxes,
            covariances=0.5 * (covs + covs.swapaxes(1, 2)),
            scores=last[:, 4].copy(),
            labels=s.label[rows],
            detection_index=s.det_index[rows],
        )


def _first_round_cost(
    s: TrackStore,
    det_boxes: FloatArray,
    det_scores: FloatArray,
    trk_boxes: FloatArray,
    delta_t: int,
    inertia: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Direction-consistency cost and IoU of the first association, both (D, T).

    Also returns ``k_previous_obs`` (T, 5) of every track (:func:`_previous_obs`).

    ``angle[d, t] = inertia * valid_t * (pi / 2 - arccos(cos)) / pi * score_d`` with
    ``cos`` between track t's velocity and the direction from its previous observation
    (``delta_t`` back) to detection d, in the reference's order of operations.
    """
    prev_all = _previous_obs(s, None, delta_t)
    prev = prev_all
    never = s.hits <= 0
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
    vel = np.where(s.has_velocity[:, None], s.velocity, 0.0)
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
    return cost, iou, prev_all

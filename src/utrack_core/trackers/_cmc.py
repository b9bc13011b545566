"""Camera-motion compensation of the trackers' stores (SPEC: docs/camera_motion.md).

Every track of a store, tracked, unconfirmed and lost alike, is moved into the current
frame's pixels by the warp primitives of :mod:`utrack_core.camera_motion`: the filter
state and covariance and everything kept for later steps (ByteTrack's last observed box
and covariance; OC-SORT's last observation, the observation history its velocity
direction comes from, the direction itself, the last measurement and the saved prior of
its observation-centric re-update). Inputs are trusted (the tracker validates the warp).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray
from ..camera_motion import (
    as_camera_warp,
    estimate_shift_from_innovations,
    is_identity_warp,
    warp_box_covariances,
    warp_boxes,
    warp_directions,
    warp_sort_state,
    warp_xyah_state,
)
from ..errors import UtrackError
from ._np_track import mean_to_xyxy, x_to_xyxy
from ._store import TrackStore

__all__ = [
    "INNOVATIONS",
    "camera_warp_of",
    "predicted_boxes",
    "warp_bytetrack_store",
    "warp_ocsort_store",
]

#: ``update(camera_motion=INNOVATIONS)``: estimate the warp from the tracker's own matches.
INNOVATIONS = "innovations"


def camera_warp_of(
    camera_motion: npt.ArrayLike | str | None,
    preview: Callable[[], tuple[FloatArray, FloatArray]],
) -> FloatArray | None:
    """Return the validated warp of ``update(camera_motion=...)``; None: nothing moves.

    `preview` returns (predicted boxes of the tracks confirmed last frame, this frame's
    high-score detection boxes), both xyxy: what the ``"innovations"`` estimate reads.
    """
    if camera_motion is None:
        return None
    if isinstance(camera_motion, str):
        if camera_motion != INNOVATIONS:
            raise UtrackError(
                f"camera_motion must be a (2, 3) affine, {INNOVATIONS!r} or None, "
                f"got {camera_motion!r}"
            )
        A = estimate_shift_from_innovations(*preview())
    else:
        A = as_camera_warp(camera_motion)
    return None if is_identity_warp(A) else A


def predicted_boxes(mean: FloatArray, gap: int, xyah: bool) -> FloatArray:
    """Return xyxy boxes (T, 4) of constant-velocity predictions `gap` frames on."""
    z = mean[:, :4] + gap * (mean[:, 4:8] if xyah else np.pad(mean[:, 4:7], ((0, 0), (0, 1))))
    if xyah:
        return mean_to_xyxy(z)
    z[:, 2:] = np.maximum(z[:, 2:], 1e-12)
    return x_to_xyxy(z)


def warp_bytetrack_store(s: TrackStore, A: FloatArray) -> None:
    """Warp ByteTrack's rows in place: state, covariance, last observed box and covariance."""
    if len(s) == 0:
        return
    mean, cov = warp_xyah_state(s.mean, s.cov, A)
    s.mean[...] = mean
    s.cov[...] = cov
    s.obs_box[...] = warp_boxes(s.obs_box, A)
    s.obs_cov[...] = warp_box_covariances(s.obs_cov, A)


def warp_ocsort_store(s: TrackStore, A: FloatArray, xyah: bool) -> None:
    """Warp OC-SORT's rows in place (`xyah`: the filter state is ``[cx, cy, a, h]``)."""
    if len(s) == 0:
        return
    warp = warp_xyah_state if xyah else warp_sort_state
    mean, cov = warp(s.mean, s.cov, A)
    s.mean[...] = mean
    s.cov[...] = cov
    frozen = np.flatnonzero(s.frozen)
    if len(frozen):  # the saved prior that ORU replays from
        m, c = warp(s.saved_mean[frozen], s.saved_cov[frozen], A)
        s.saved_mean[frozen] = m
        s.saved_cov[frozen] = c
    seen = np.flatnonzero(s.last_obs.sum(axis=1) >= 0)  # the reference's "has an observation"
    if len(seen):
        s.last_obs[seen, :4] = warp_boxes(s.last_obs[seen, :4], A)
        s.obs_cov[seen] = warp_box_covariances(s.obs_cov[seen], A)
    s.last_z[...] = warp(s.last_z, None, A)[0]  # set at birth: valid on every row
    ring = s.ring_obs
    held = s.ring_age >= 0  # slots that hold an observation (the others are -1 sentinels)
    if held.any():
        ring[held, :4] = warp_boxes(ring[held, :4], A)
    moving = np.flatnonzero(s.has_velocity)
    if len(moving):
        s.velocity[moving] = warp_directions(s.velocity[moving], A)

"""Camera motion for offline refinement: a sequence's per-frame warps, composed over gaps.

The refinement steps work in image pixels; with a moving camera a gap filled by a straight
line or by the constant-velocity model, and a stitch gate between forward and backward
predictions, are off by the camera's motion. These helpers apply each frame's warp with
the box model of :mod:`utrack_core.camera_motion` (centre by the affine, width by ``a11``,
height by ``a22``): the filter warps its state into each new frame before it predicts, as
the trackers do, and a gap's end boxes are carried into the frame they fill.

A warp chain keeps the centre's affine and the two size factors apart, ``(M, t, s)``: the
box model of a composed or inverted warp is the product of the factors (``s``), not the
composed affine's diagonal, and chains of it stay exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ..camera_motion import as_camera_warp
from ..errors import UtrackError
from ..kalman import Gaussian

__all__ = ["BoxWarps", "FrameWarps", "as_frame_warps"]


@dataclass(frozen=True, slots=True)
class BoxWarps:
    """K box warps: centres by ``M c + t`` (K, 2, 2), (K, 2); widths, heights by ``s`` (K, 2)."""

    M: FloatArray
    t: FloatArray
    s: FloatArray

    @classmethod
    def identity(cls, k: int) -> BoxWarps:
        """K identity warps."""
        return cls(np.broadcast_to(np.eye(2), (k, 2, 2)).copy(), np.zeros((k, 2)), np.ones((k, 2)))

    def then(self, other: BoxWarps) -> BoxWarps:
        """Compose: these warps, then `other` (``other ∘ self``)."""
        return BoxWarps(other.M @ self.M, np.einsum("kij,kj->ki", other.M, self.t) + other.t,
                        other.s * self.s)

    def inverse(self) -> BoxWarps:
        """Invert: ``M^-1``, ``-M^-1 t``, ``1 / s``."""
        inv = np.linalg.inv(self.M).astype(np.float64, copy=False)
        return BoxWarps(inv, -np.einsum("kij,kj->ki", inv, self.t), 1.0 / self.s)

    def where(self, mask: npt.NDArray[np.bool_], other: BoxWarps) -> BoxWarps:
        """Per row: this warp where `mask`, else `other`'s."""
        return BoxWarps(np.where(mask[:, None, None], self.M, other.M),
                        np.where(mask[:, None], self.t, other.t),
                        np.where(mask[:, None], self.s, other.s))

    def box_jacobian(self) -> FloatArray:
        """(K, 4, 4) Jacobian of xyxy boxes (``x1 = cx - w / 2`` and alike)."""
        (m11, m12), (m21, m22) = self.M[:, 0].T, self.M[:, 1].T
        sx, sy = self.s[:, 0], self.s[:, 1]
        J = np.zeros((len(self.M), 4, 4))
        for row, sign in ((0, 1.0), (2, -1.0)):  # x1 (row 0) and x2 (row 2)
            J[:, row] = np.stack([(m11 + sign * sx) / 2, m12 / 2, (m11 - sign * sx) / 2,
                                  m12 / 2], axis=-1)
            J[:, row + 1] = np.stack([m21 / 2, (m22 + sign * sy) / 2, m21 / 2,
                                      (m22 - sign * sy) / 2], axis=-1)
        return J

    def boxes(self, boxes: FloatArray, covs: FloatArray | None) -> tuple[
        FloatArray, FloatArray | None
    ]:
        """Warp xyxy boxes (K, 4) and their covariances (K, 4, 4) (or None)."""
        J = self.box_jacobian()
        out = np.einsum("kij,kj->ki", J, boxes) + np.tile(self.t, 2)
        if covs is None:
            return out, None
        c = J @ covs @ J.swapaxes(-1, -2)
        return out, 0.5 * (c + c.swapaxes(-1, -2))

    def xyah_jacobian(self) -> FloatArray:
        """(K, 8, 8) Jacobian of ``[cx, cy, a, h]`` and their velocities (block diagonal)."""
        J = np.zeros((len(self.M), 8, 8))
        for o in (0, 4):
            J[:, o:o + 2, o:o + 2] = self.M
            J[:, o + 2, o + 2] = self.s[:, 0] / self.s[:, 1]
            J[:, o + 3, o + 3] = self.s[:, 1]
        return J

    def xyah(self, state: Gaussian) -> Gaussian:
        """Warp ``[cx, cy, a, h, v...]`` states (K, 8) and covariances (K, 8, 8)."""
        J = self.xyah_jacobian()
        mean = np.einsum("kij,kj->ki", J, state.mean)
        mean[:, :2] += self.t
        cov = J @ state.cov @ J.swapaxes(-1, -2)
        return Gaussian(mean, 0.5 * (cov + cov.swapaxes(-1, -2)))


@dataclass(frozen=True, slots=True)
class FrameWarps:
    """A sequence's camera warps: ``warps[f - 1]`` moves MOT frame ``f - 1``'s pixels into f's."""

    warps: FloatArray

    def _into(self, frames: IntArray) -> BoxWarps:
        A = self.warps[np.clip(frames - 1, 0, len(self.warps) - 1)]
        return BoxWarps(A[:, :, :2], A[:, :, 2], np.stack([A[:, 0, 0], A[:, 1, 1]], axis=-1))

    def step(self, frames: IntArray, reverse: bool = False) -> BoxWarps:
        """Return the warp into each of `frames` from the frame before (`reverse`: after) it.

        Frames outside the sequence get a valid stand-in warp (for padding cells).
        """
        return self._into(frames + 1).inverse() if reverse else self._into(frames)

    def between(self, start: IntArray, end: IntArray) -> BoxWarps:
        """Return the warps (K) from the pixels of frame ``start[k]`` to those of ``end[k]``."""
        n = int(np.abs(end - start).max()) if len(start) else 0
        fwd = end >= start
        out = BoxWarps.identity(len(start))
        for k in range(n):  # one frame at a time: a gap is at most a few tens of frames
            at = np.where(fwd, start + k + 1, start - k - 1)
            moved = out.then(self.step(at, reverse=False).where(fwd, self.step(at, True)))
            out = moved.where(k < np.abs(end - start), out)
        return out


def as_frame_warps(
    camera_motion: npt.ArrayLike | FrameWarps | None, last_frame: int
) -> FrameWarps | None:
    """Check a refinement's ``camera_motion``; None when absent or every warp is the identity.

    Parameters
    ----------
    camera_motion : array_like, shape (N, 2, 3), FrameWarps or None
        ``camera_motion[f - 1]`` is the warp from MOT frame ``f - 1`` into frame ``f``
        (:func:`utrack_core.io.gmc.read_gmc`'s lines); None: a still camera.
    last_frame : int
        The last frame of the tracks: it must have a warp.

    Raises
    ------
    UtrackError
        For a wrong shape, too few warps, or a warp that is not an orientation-keeping
        invertible affine (named by its MOT frame).
    """
    if camera_motion is None or isinstance(camera_motion, FrameWarps):
        return camera_motion
    warps = np.asarray(camera_motion, dtype=np.float64)
    if warps.ndim != 3 or warps.shape[1:] != (2, 3):
        raise UtrackError(f"camera_motion must be per-frame warps of shape (N, 2, 3) "
                          f"(warps[f - 1] enters MOT frame f), got shape {warps.shape}")
    if len(warps) < last_frame:
        raise UtrackError(
            f"camera_motion has {len(warps)} warps (MOT frames 1-{len(warps)}) but the tracks "
            f"reach frame {last_frame}; give one warp per frame of the sequence"
        )
    for k, A in enumerate(warps):
        as_camera_warp(A, f"camera_motion[{k}] (into MOT frame {k + 1})")
    if np.array_equal(warps, np.broadcast_to(np.eye(2, 3), warps.shape)):
        return None  # a still camera: exactly the refinement without camera motion
    return FrameWarps(warps)

"""Estimate the camera warp between video frames: sparse optical flow + RANSAC similarity.

The method of BoT-SORT's default ``GMC(method="sparseOptFlow")`` (``tracker/gmc.py``, MIT),
written from its description: each frame is converted to grey and downscaled (by 2 by
default); corners of the previous frame (``goodFeaturesToTrack``) are followed into the
current one (pyramidal Lucas-Kanade, ``calcOpticalFlowPyrLK``) and a 4-parameter similarity
(rotation, uniform zoom, translation) is fitted with RANSAC (``estimateAffinePartial2D``).
The result is a warp ``A`` (2, 3) from previous-frame to current-frame pixels of the full
frame, the convention of :mod:`utrack_core.camera_motion` and the GMC files
(:mod:`utrack_core.io.gmc`).

Two differences from BoT-SORT, both for accuracy: corners inside the detection boxes (the
moving objects) and near the border are not used, and the points are mapped back to
full-frame pixel coordinates (pixel centres, ``x = (u + 0.5) s - 0.5``) *before* the fit,
so the warp needs no rescaling and its residuals are in full-frame pixels (BoT-SORT fits
on the small frame and multiplies the translation by the scale, which is off by
``0.5 (1 - a11)`` px: 0.005 px for a 1 % zoom).

Every warp carries its own uncertainty: the RMS of the RANSAC inliers' residuals (pixels),
their number, and the least-squares covariance of the similarity's ``(a, b, tx, ty)``
over the inliers, ``s^2 (G^T G)^-1`` with ``s^2`` the residuals' variance per coordinate
(``|r|^2`` summed over ``2 n - 4`` degrees of freedom) and ``G`` the stacked Jacobians of
:func:`~utrack_core.camera_motion.similarity_parameter_jacobian`. It assumes independent
residuals, so it is a lower bound (docs/camera_motion.md measures how far). Too few
tracked corners, or a fit OpenCV rejects, give the identity with 0 inliers, an RMS of NaN
and a zero covariance.

OpenCV is imported when the estimator first runs (the ``draw`` extra); importing this
module needs only NumPy.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ..camera_motion import similarity_parameter_jacobian
from ..errors import UtrackError

__all__ = [
    "BORDER_FRACTION",
    "DOWNSCALE",
    "MIN_INLIERS",
    "RANSAC_THRESHOLD_PX",
    "CameraMotionEstimate",
    "SparseFlowEstimator",
    "estimate_camera_motion",
]

#: Frames are downscaled by this factor before corners are found (BoT-SORT's default):
#: four times fewer pixels, and the flow of a 1080p frame stays within LK's search window.
DOWNSCALE = 2.0
#: Fewer RANSAC inliers than this and the warp is the identity (BoT-SORT asks for more
#: than 4 tracked points): a similarity has 4 parameters, and a handful of points is
#: usually one moving object.
MIN_INLIERS = 5
#: Corners within this fraction of the frame's width or height from its border are not
#: used (BoT-SORT's ORB mask keeps 2 %-98 %): a border is often a burned-in logo or black
#: padding that does not move with the scene.
BORDER_FRACTION = 0.02
#: RANSAC inlier threshold in pixels of the *downscaled* frame (OpenCV's default, 3).
RANSAC_THRESHOLD_PX = 3.0
# goodFeaturesToTrack settings of BoT-SORT's sparseOptFlow.
_Fit = tuple[FloatArray, float, int, FloatArray]  # warp, rms px, inliers, (4, 4) covariance
_NO_FIT: _Fit = (np.eye(2, 3), float("nan"), 0, np.zeros((4, 4)))
_FEATURES = {"maxCorners": 1000, "qualityLevel": 0.01, "minDistance": 1, "blockSize": 3,
             "useHarrisDetector": False, "k": 0.04}


@dataclass(frozen=True)
class CameraMotionEstimate:
    """Camera warps of a clip and how well each one fits.

    Attributes
    ----------
    warps : ndarray of float64, shape (N, 2, 3)
        ``warps[k]``: frame ``k - 1`` to frame ``k`` (``warps[0]`` is the identity), as a
        GMC file's line ``k``.
    rms : ndarray of float64, shape (N,)
        RMS distance (full-frame pixels) between the inlier corners of frame ``k - 1``
        warped by ``warps[k]`` and where they were tracked to in frame ``k``; NaN where
        no warp was fitted (frame 0, too few corners).
    inliers : ndarray of int64, shape (N,)
        Number of RANSAC inliers (0 where no warp was fitted).
    covariances : ndarray of float64, shape (N, 4, 4)
        Least-squares covariance of ``warps[k]``'s ``(a, b, tx, ty)``
        (``M = [[a, -b], [b, a]]``; pixels² for the translation), zeros where no warp was
        fitted (:func:`utrack_core.camera_motion.warp_position_covariance` maps it to points).
    """

    warps: FloatArray
    rms: FloatArray
    inliers: IntArray
    covariances: FloatArray


class SparseFlowEstimator:
    """Frame-by-frame estimator: :meth:`step` returns the warp from the previous frame.

    Parameters
    ----------
    downscale : float, keyword-only
        Frames are shrunk by this factor before corners are found (>= 1).
    min_inliers : int, keyword-only
        Least RANSAC inliers for a warp; fewer give the identity.

    Examples
    --------
    >>> est = SparseFlowEstimator()            # doctest: +SKIP
    >>> est.step(frame0)                       # doctest: +SKIP
    (array([[1., 0., 0.], [0., 1., 0.]]), nan, 0)
    >>> A, rms, n, cov = est.step_with_covariance(frame1)  # doctest: +SKIP
    """

    def __init__(self, *, downscale: float = DOWNSCALE, min_inliers: int = MIN_INLIERS) -> None:
        if not downscale >= 1.0:
            raise UtrackError(f"downscale must be >= 1, got {downscale}")
        if min_inliers < 3:
            raise UtrackError(f"min_inliers must be >= 3 (a similarity needs 2 points and "
                              f"RANSAC a third to check them), got {min_inliers}")
        self.downscale = float(downscale)
        self.min_inliers = int(min_inliers)
        self._cv2: Any = None
        self._prev: Any = None
        self._prev_points: Any = None

    def reset(self) -> None:
        """Forget the previous frame (the next :meth:`step` returns the identity)."""
        self._prev = self._prev_points = None

    def step(
        self, frame: npt.NDArray[np.uint8], boxes: FloatArray | None = None
    ) -> tuple[FloatArray, float, int]:
        """Take the next frame; return ``(warp (2, 3), rms px, inliers)`` from the previous one.

        Parameters
        ----------
        frame : ndarray of uint8, shape (H, W, 3) RGB or (H, W) grey
            The next frame; every frame must have the first one's size.
        boxes : ndarray of float64, shape (M, 4), optional
            xyxy pixel boxes of this frame's moving objects: no corner inside them is
            followed into the next frame.

        Returns
        -------
        (ndarray of float64, shape (2, 3), float, int)
            The warp (the identity for the first frame, or too few inliers), the RMS of
            the inliers' residuals in pixels (NaN without a fit) and the inlier count.
        """
        A, rms, n, _ = self.step_with_covariance(frame, boxes)
        return A, rms, n

    def step_with_covariance(
        self, frame: npt.NDArray[np.uint8], boxes: FloatArray | None = None
    ) -> tuple[FloatArray, float, int, FloatArray]:
        """As :meth:`step`, plus the (4, 4) covariance of the warp's ``(a, b, tx, ty)``.

        Zeros where no warp was fitted (see :class:`CameraMotionEstimate`).
        """
        gray = self._small_gray(frame)
        if self._prev is not None and gray.shape != self._prev.shape:
            raise UtrackError(f"frame of size {frame.shape[1]}x{frame.shape[0]} after frames "
                              "of another size; every frame of a clip must have one size")
        result = _NO_FIT
        if self._prev_points is not None and len(self._prev_points) >= self.min_inliers:
            result = self._fit(self._prev, gray, self._prev_points)
        self._prev = gray
        self._prev_points = self._corners(gray, boxes)
        return result[0].copy(), result[1], result[2], result[3].copy()

    def _small_gray(self, frame: npt.NDArray[np.uint8]) -> Any:
        cv2 = self._opencv()
        image = np.asarray(frame)
        if image.dtype != np.uint8 or image.ndim not in (2, 3) or (
                image.ndim == 3 and image.shape[2] != 3):
            raise UtrackError(f"a frame must be an (H, W, 3) RGB or (H, W) grey uint8 image, "
                              f"got {image.dtype} of shape {image.shape}")
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if self.downscale > 1.0:
            h, w = gray.shape
            size = (max(int(w / self.downscale), 1), max(int(h / self.downscale), 1))
            gray = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
        return gray

    def _corners(self, gray: Any, boxes: FloatArray | None) -> Any:
        mask = np.zeros(gray.shape, dtype=np.uint8)
        h, w = gray.shape
        bx, by = int(BORDER_FRACTION * w), int(BORDER_FRACTION * h)
        mask[by:h - by, bx:w - bx] = 255
        if boxes is not None and len(boxes):
            small = np.asarray(boxes, dtype=np.float64) / self.downscale
            lo = np.floor(small[:, :2]).astype(np.int64).clip(0, [w, h])
            hi = np.ceil(small[:, 2:]).astype(np.int64).clip(0, [w, h])
            for (x1, y1), (x2, y2) in zip(lo, hi, strict=True):
                mask[y1:y2, x1:x2] = 0
        return self._opencv().goodFeaturesToTrack(gray, mask=mask, **_FEATURES)

    def _fit(self, prev: Any, gray: Any, points: Any) -> _Fit:
        cv2 = self._opencv()
        moved, status, _ = cv2.calcOpticalFlowPyrLK(prev, gray, points, None)
        ok = status.reshape(-1) == 1
        src = self._full_res(points.reshape(-1, 2)[ok])
        dst = self._full_res(moved.reshape(-1, 2)[ok])
        if len(src) < self.min_inliers:
            return _NO_FIT
        A, inl = cv2.estimateAffinePartial2D(
            src, dst, method=cv2.RANSAC,
            ransacReprojThreshold=RANSAC_THRESHOLD_PX * self.downscale)
        if A is None or inl is None:
            return _NO_FIT
        keep = inl.reshape(-1).astype(bool)
        n = int(keep.sum())
        if n < self.min_inliers:
            return _NO_FIT
        warp = np.asarray(A, dtype=np.float64)
        residual = src[keep] @ warp[:, :2].T + warp[:, 2] - dst[keep]
        rms = float(np.sqrt((residual**2).sum(axis=1).mean()))
        G = similarity_parameter_jacobian(src[keep]).reshape(-1, 4)  # (2n, 4)
        variance = float((residual**2).sum()) / (2 * n - 4)  # per coordinate
        try:
            cov = variance * np.linalg.solve(G.T @ G, np.eye(4))
        except np.linalg.LinAlgError:  # inliers on one point: the fit is not determined
            return _NO_FIT
        return warp, rms, n, 0.5 * (cov + cov.T)

    def _full_res(self, uv: Any) -> FloatArray:
        """Small-frame pixel coordinates to full-frame ones (pixel centres line up)."""
        s = self.downscale
        out: FloatArray = (np.asarray(uv, dtype=np.float64) + 0.5) * s - 0.5
        return out

    def _opencv(self) -> Any:
        if self._cv2 is None:
            from ._deps import require_cv2

            self._cv2 = require_cv2("estimating camera motion")
        return self._cv2


def estimate_camera_motion(
    frames: Iterable[npt.NDArray[np.uint8]],
    boxes: Iterable[FloatArray | None] | None = None,
    *,
    downscale: float = DOWNSCALE,
    min_inliers: int = MIN_INLIERS,
) -> CameraMotionEstimate:
    """Estimate the camera warp into every frame of a clip (a GMC file's lines).

    Parameters
    ----------
    frames : iterable of ndarray of uint8, (H, W, 3) RGB or (H, W) grey
        The clip, in order.
    boxes : iterable of (ndarray of float64, shape (M, 4)) or None, optional
        Per frame, xyxy pixel boxes of moving objects to leave out (None or empty: none);
        as many entries as frames.
    downscale : float, keyword-only
        See :class:`SparseFlowEstimator`.
    min_inliers : int, keyword-only
        See :class:`SparseFlowEstimator`.

    Returns
    -------
    CameraMotionEstimate
        ``warps`` (N, 2, 3) with ``warps[0]`` the identity, ``rms`` (N,), ``inliers``
        (N,) and ``covariances`` (N, 4, 4).

    Raises
    ------
    UtrackError
        If `boxes` has another length than `frames`, or a frame is not an image.
    ImportError
        If OpenCV is not installed.

    Examples
    --------
    Needs OpenCV, so not run as a doctest (tests/core/test_cmc_video.py runs it):

    >>> rng = np.random.default_rng(0)                                # doctest: +SKIP
    >>> texture = (rng.random((240, 330)) * 255).astype(np.uint8)     # doctest: +SKIP
    >>> clip = [texture[:, 0:320], texture[:, 4:324]]  # pans right   # doctest: +SKIP
    >>> estimate_camera_motion(clip).warps[1][:, 2].round(1)          # doctest: +SKIP
    array([-4.,  0.])
    """
    est = SparseFlowEstimator(downscale=downscale, min_inliers=min_inliers)
    warps, rms, inliers, covs = [], [], [], []
    for frame, frame_boxes in _paired(frames, boxes):
        A, r, n, cov = est.step_with_covariance(frame, frame_boxes)
        warps.append(A)
        rms.append(r)
        inliers.append(n)
        covs.append(cov)
    return CameraMotionEstimate(
        warps=np.asarray(warps, dtype=np.float64).reshape(-1, 2, 3),
        rms=np.asarray(rms, dtype=np.float64),
        inliers=np.asarray(inliers, dtype=np.int64),
        covariances=np.asarray(covs, dtype=np.float64).reshape(-1, 4, 4),
    )


def _paired(
    frames: Iterable[npt.NDArray[np.uint8]], boxes: Iterable[FloatArray | None] | None
) -> Iterator[tuple[npt.NDArray[np.uint8], FloatArray | None]]:
    if boxes is None:
        for frame in frames:
            yield frame, None
        return
    frame_iter, box_iter = iter(frames), iter(boxes)
    count = 0
    for frame in frame_iter:
        b = next(box_iter, _MISSING)
        if b is _MISSING:
            raise UtrackError(f"boxes has {count} entries for a clip of more frames; give "
                              "one entry (or None) per frame")
        count += 1
        yield frame, b
    if next(box_iter, _MISSING) is not _MISSING:
        raise UtrackError(f"boxes has more entries than the clip's {count} frames; give "
                          "one entry (or None) per frame")


_MISSING: Any = object()

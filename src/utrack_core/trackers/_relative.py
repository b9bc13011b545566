"""Scale-free detection uncertainty: each detection's spread against a running reference.

A covariance model's absolute scale depends on the detector and on how it was calibrated;
what transfers between detectors is how uncertain one detection is *relative to the
others*. :func:`relative_uncertainty` reduces a box covariance to one number, the RMS
corner standard deviation in units of the box's own width and height, and
:class:`UncertaintyReference` keeps the geometric mean of that number over the
high-score detections a tracker has seen so far. Their ratio ``u / u_ref`` is what the
``calibrated`` UncertaintyTrack variant uses (``measurement_noise="scaled"`` and
``birth_max_uncertainty``): about 1 for a typical confident detection, whatever the
detector.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray

__all__ = ["RATIO_RANGE", "UncertaintyReference", "noise_factor", "relative_uncertainty"]

#: ``u / u_ref`` is clipped to this range before use: a Kalman gain of ~1 (or ~0) from one
#: extreme covariance would let a single detection take over (or be ignored by) a track.
RATIO_RANGE = (0.25, 4.0)


def relative_uncertainty(boxes: FloatArray, covariances: FloatArray) -> FloatArray:
    """RMS corner standard deviation relative to the box size.

    Parameters
    ----------
    boxes : ndarray of float64, shape (N, 4)
        xyxy pixels with positive width and height.
    covariances : ndarray of float64, shape (N, 4, 4)
        Over ``(x1, y1, x2, y2)``, pixels².

    Returns
    -------
    ndarray of float64, shape (N,)
        ``sqrt(mean(S00 / w², S11 / h², S22 / w², S33 / h²))``, unitless; 0.05 means the
        corners are uncertain by about 5 % of the box size.
    """
    n = len(boxes)
    if n == 0:
        return np.zeros(0)
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    diag = covariances.reshape(n, 16)[:, ::5]
    rel = (diag[:, 0] + diag[:, 2]) / (w * w) + (diag[:, 1] + diag[:, 3]) / (h * h)
    out: FloatArray = np.sqrt(0.25 * rel)
    return out


class UncertaintyReference:
    """Running geometric mean of the relative uncertainty of high-score detections.

    Causal (a frame's detections enter before its ratios are taken) and deterministic;
    :meth:`reset` forgets it with the tracker. Detections with a non-positive or
    non-finite value (zero covariance) do not enter.
    """

    __slots__ = ("_count", "_sum")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget every detection seen."""
        self._sum = 0.0
        self._count = 0

    def ratios(self, u: FloatArray, reference_mask: BoolArray) -> FloatArray:
        """Add ``u[reference_mask]`` to the reference, then return ``u / u_ref`` (N,).

        It is 1 everywhere while no detection has entered the reference. Users of the
        ratio as a noise factor clip it to :data:`RATIO_RANGE`.
        """
        ref = u[reference_mask]
        return self.ratios_given(u, ref[np.isfinite(ref) & (ref > 0)])

    def ratios_given(self, u: FloatArray, ref: FloatArray) -> FloatArray:
        """:meth:`ratios` with the entering values already picked.

        `ref` must be ``u[reference_mask]`` without its non-finite and non-positive
        entries, in row order (what the trackers' kernels return, ``rel_uncertainty``).
        """
        if len(ref):
            self._sum += float(np.log(ref).sum())
            self._count += len(ref)
        if self._count == 0:
            return np.ones(len(u))
        u_ref = float(np.exp(self._sum / self._count))
        out: FloatArray = u / u_ref
        return out


def noise_factor(ratio: FloatArray) -> FloatArray:
    """Variance factor ``clip(ratio, *RATIO_RANGE) ** 2`` for the base tracker's R (N,)."""
    out: FloatArray = np.clip(ratio, *RATIO_RANGE) ** 2
    return out

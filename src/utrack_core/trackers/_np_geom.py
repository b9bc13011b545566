"""NumPy kernels of the uncertainty extensions: the public primitives, for trusted inputs.

Each is the implementation behind a public, validating function (``relaxed``:
:func:`utrack_core.ellipse.relax_boxes`; ``entropy``: ``ellipse.gaussian_entropy``;
``det_noise``: ``kalman.detection_measurement_noise``; ``giou_dense``/``giou_pairs``/
``iou_dense``: ``boxes.box_giou``/``box_iou``), called on inputs a ``Detections`` validated
once; :func:`ellipse_masks` applies ``ellipse.ellipse_filter`` at both thresholds in one pass
and :func:`rel_uncertainty` :func:`._relative.relative_uncertainty` to the valid rows.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray
from ..boxes import _giou_pairs_trusted as giou_pairs
from ..boxes import _giou_trusted as giou_dense  # GIoU's one home
from ..boxes import _iou_trusted as iou_dense
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import _corner_axes_trusted, _ellipse_keep, _entropy_trusted, chi2_2dof_quantile
from ..ellipse import _relaxed_trusted as relaxed
from ..kalman import _measurement_noise_trusted as det_noise
from ._relative import relative_uncertainty

__all__ = [
    "det_noise", "ellipse_masks", "entropy", "giou_dense", "giou_pairs", "iou_dense",
    "rel_uncertainty", "relaxed",
]


def ellipse_masks(
    dets: Detections, unc: UncertaintyConfig
) -> tuple[BoolArray | None, BoolArray | None]:
    """Return the ellipse filter of every detection at ``tau1`` and ``tau2`` (None when off).

    :func:`utrack_core.ellipse.ellipse_filter` without ``image_size`` (the trackers never
    clip), the axes computed once per frame for both thresholds.
    """
    covs = dets.covariances
    if not unc.ellipse_filter or covs is None:
        return None, None
    boxes = dets.boxes
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    major, minor = _corner_axes_trusted(covs, chi2_2dof_quantile(unc.ellipse_prob),
                                        unc.ellipse_rule)
    rule = unc.ellipse_rule
    return (_ellipse_keep(major, minor, w, h, unc.tau1, rule),
            _ellipse_keep(major, minor, w, h, unc.tau2, rule))


def entropy(covs: FloatArray | None, n: int) -> FloatArray:
    """Differential entropy (K,) of 4-D box Gaussians, jittered where singular; zeros if None."""
    return np.zeros(n) if covs is None else _entropy_trusted(covs)


def rel_uncertainty(
    boxes: FloatArray, covs: FloatArray, valid: BoolArray, ref_mask: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """Relative uncertainty of the `valid` rows (0 elsewhere), and its reference values.

    Returns ``u`` (K,) from :func:`._relative.relative_uncertainty` on the valid rows,
    and ``u[ref_mask]`` without its non-finite and non-positive values, in row order
    (what :meth:`._relative.UncertaintyReference.ratios_given` takes).
    """
    u = np.zeros(len(boxes))
    u[valid] = relative_uncertainty(boxes[valid], covs[valid])
    ref = u[ref_mask]
    return u, ref[np.isfinite(ref) & (ref > 0)]

"""Settings of the offline refinement steps, with the source of every default."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..costs import CHI2_4DOF_95
from ..kalman import XYAHMotionModel

__all__ = ["STEPS", "RECOMMENDED_STEPS", "MeasurementSource", "RefineConfig", "Step"]

#: A refinement step, applied in the order given.
Step = Literal["stitch", "interpolate", "smooth"]
#: Every step, in the order :func:`~utrack_core.refine.refine_tracks` expects them.
STEPS: tuple[Step, ...] = ("stitch", "interpolate", "smooth")
#: What ``utrack track --offline`` runs: the smoother alone, the best of the steps on MOT17
#: half-val for both trackers; stitching lowers IDF1 there (docs/offline.md, measurements).
RECOMMENDED_STEPS: tuple[Step, ...] = ("smooth",)

#: Measurement noise of the smoother: ByteTrack's height-proportional R, or each row's
#: own box covariance (as the tracker reported it).
MeasurementSource = Literal["fixed", "covariance"]


@dataclass(frozen=True, slots=True, kw_only=True)
class RefineConfig:
    """Settings of :func:`~utrack_core.refine.refine_tracks`.

    Interpolation defaults are those of ifzhang/ByteTrack ``tools/interpolation.py`` as its
    ``__main__`` calls ``dti(txt_path, save_path, n_min=5, n_dti=20)`` for the published
    MOTChallenge numbers (the function's own default ``n_min=25`` is not what they used).

    Attributes
    ----------
    interpolate_min_rows : int
        ``n_min = 5``: only tracks with *more* than this many rows are interpolated.
    interpolate_max_step : int
        ``n_dti = 20``: a gap between consecutive rows at frames ``f1 < f2`` is filled
        when ``1 < f2 - f1 < n_dti`` (at most ``n_dti - 2`` missing frames).
    filled_score : float
        Score of an interpolated row (``data_dti[n, 6] = 1`` in the reference; its writer
        then prints ``-1`` for every row, which no MOT metric reads).
    stitch_max_gap : int
        Longest gap, in frames from the last row of one track to the first row of a later
        one, that stitching bridges: 30, ByteTrack's ``track_buffer`` at 30 fps (the
        longest a live tracker keeps a lost track).
    stitch_gate : float
        Largest squared Mahalanobis distance (4 degrees of freedom, over ``cx, cy, a, h``)
        between the forward and the backward prediction for a link: the chi-square 95 %
        quantile ``costs.CHI2_4DOF_95``, so a true continuation passes 95 % of the time
        under the motion model; nothing tuned on data.
    stitch_min_rows : int
        Tracks with fewer rows take no part in stitching: a velocity from fewer rows is
        too uncertain to predict 30 frames (3 rows: the shortest track for which the
        constant-velocity filter has seen two velocity differences).
    smooth_max_gap : int
        The smoother fills a gap of up to this many missing frames between two rows of a
        track (default as interpolation: ``n_dti - 2 = 18``); longer gaps are left empty.
    smooth_measurement_noise : {"fixed", "covariance"}
        ``"fixed"``: ByteTrack's height-proportional R (the tracker's own model);
        ``"covariance"``: each row's covariance mapped to ``cx, cy, a, h``.
    motion : XYAHMotionModel
        The motion model of stitching and smoothing: ByteTrack's constant velocity over
        ``[cx, cy, a, h]`` with its noise parameters.
    """

    interpolate_min_rows: int = 5  # n_min of the published call
    interpolate_max_step: int = 20  # n_dti
    filled_score: float = 1.0  # data_dti[n, 6:] = [1, -1, -1, -1]
    stitch_max_gap: int = 30  # ByteTrack --track_buffer
    stitch_gate: float = CHI2_4DOF_95
    stitch_min_rows: int = 3
    smooth_max_gap: int = 18  # n_dti - 2, as interpolation
    smooth_measurement_noise: MeasurementSource = "fixed"
    motion: XYAHMotionModel = field(default_factory=XYAHMotionModel)

    def __post_init__(self) -> None:
        for name in ("interpolate_min_rows", "stitch_max_gap", "stitch_min_rows",
                     "smooth_max_gap", "interpolate_max_step"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"RefineConfig.{name} must be an int >= 0, got {value!r}")
        if not self.stitch_gate > 0:
            raise ValueError(f"RefineConfig.stitch_gate must be > 0, got {self.stitch_gate!r}")
        if self.smooth_measurement_noise not in ("fixed", "covariance"):
            raise ValueError(
                "RefineConfig.smooth_measurement_noise must be 'fixed' or 'covariance', got "
                f"{self.smooth_measurement_noise!r}"
            )

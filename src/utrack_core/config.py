"""Typed, frozen tracker configurations and helpers to build them from mappings.

Every hyperparameter lives in a frozen, keyword-only dataclass whose default is the
published value, with its source named next to it. ``config_from_mapping`` rejects
unknown keys (TrackEval accepts typos silently); ``apply_overrides`` implements the
command line's ``--set key=value``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from .ellipse import EllipseRule
from .errors import UtrackError
from .kalman import MeasurementNoise

__all__ = [
    "ByteTrackConfig",
    "OCSORTConfig",
    "UncertaintyConfig",
    "KEY_ALIASES",
    "apply_overrides",
    "config_from_mapping",
    "config_keys",
    "config_to_dict",
    "resolve_key",
    "unknown_key_message",
]

C = TypeVar("C")
#: The Kalman filter's noise modes plus the trackers' ``"scaled"`` and ``"nsa"``
#: (UncertaintyConfig).
TrackerMeasurementNoise = Literal[MeasurementNoise, "scaled", "nsa"]


def _check_solver(solver: str) -> None:
    if solver not in ("auto", "lap", "scipy", "numpy"):
        raise UtrackError(f"solver must be 'auto', 'lap', 'scipy' or 'numpy', got {solver!r}")


def _check_backend(backend: str) -> None:
    if backend not in ("auto", "numpy", "numba"):
        raise UtrackError(f"backend must be 'auto', 'numpy' or 'numba', got {backend!r}")


def _is_number(value: object) -> bool:
    """Tell whether `value` is a real int or float (a bool is not: it would hide a typo)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_unit(name: str, value: float, *, low: float = 0.0, high: float = 1.0) -> None:
    if not (_is_number(value) and low <= value <= high):
        raise UtrackError(f"{name} must lie in [{low}, {high}], got {value!r}")


def _check_frame_rate(value: float) -> None:
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise UtrackError(f"frame_rate must be a finite positive number, got {value!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class UncertaintyConfig:
    """The UncertaintyTrack extensions (Lee & Waslander, arXiv 2402.12303; SPEC 2-7).

    Every switch defaults to *off*, so a tracker with ``UncertaintyConfig()`` is exactly
    its baseline. :func:`utrack_core.presets.uncertaintytrack` turns them on with the
    paper's values.

    Parameters
    ----------
    measurement_noise : {"fixed", "jacobian", "released", "scaled", "nsa"}
        Extension 1. ``"fixed"``: the baseline's R. ``"jacobian"``: ``R = J S J^T`` from the
        detection covariance (paper). ``"released"``: the authors' released variant.
        ``"scaled"``: the base tracker's own R times ``(u / u_ref)^2``, the detection's
        relative uncertainty against the running reference (see
        `birth_max_uncertainty`): the motion model stays as its authors tuned it, and only
        how much one detection counts relative to the others comes from the covariance.
        ``"nsa"``: the score-only control, StrongSORT's NSA Kalman filter (Du et al.,
        "StrongSORT: Make DeepSORT Great Again", IEEE TMM 2023, eq. 5, as its released
        ``project(..., confidence)``): the base tracker's R with every standard deviation
        times ``1 - score``, i.e. R times ``(1 - score)^2``; it needs no covariances.
        Detections without covariances use the fixed R in the covariance modes.
    ellipse_filter : bool
        Extension 2: confidence-ellipse filtering with `tau1` and `tau2`.
    tau1, tau2 : float
        Thresholds before association and before the relaxation stage (paper, MOT17
        ByteTrack: 0.7 / 0.3).
    ellipse_rule : {"paper", "released", "axis_aligned"}
        See :func:`utrack_core.ellipse.ellipse_filter`.
    ellipse_prob : float
        Probability mass of the corner ellipses (0.95, paper).
    relaxation : bool
        Extension 3: a last GIoU stage on enlarged boxes.
    relaxation_min_giou : float
        A relaxed pair is accepted iff ``GIoU >= relaxation_min_giou`` (0.3, paper).
    relaxation_score_weighted : bool
        Accept iff ``GIoU * score >= relaxation_min_giou`` (OC-SORT in the released code).
    greedy_matching : bool
        Extension 4: greedy matching in the relaxation stage instead of Hungarian.
    greedy_order : {"entropy", "input"}
        Visiting order of the greedy stage: ascending entropy (paper) or the detection
        order (what the released code effectively does).
    mahalanobis_gate : float or None
        Forbid pairs whose squared Mahalanobis distance under ``H P H^T + R_det`` exceeds
        this (e.g. ``CHI2_4DOF_95 = 9.4877``); None = off. Applies to ByteTrack's first
        (high-score) and second (low-score) rounds, not to the unconfirmed round, and to
        every IoU round of OC-SORT (first association, BYTE, OCR).
    births_from_relaxed_boxes : bool
        Released OC-SORT MOT17 behaviour: new tracks start from enlarged boxes.
    ocsort_motion_noise : {"sort", "xyah"}
        OC-SORT only: its motion model. ``"sort"``: SORT's ``[cx, cy, s, r]`` filter with
        SORT's ``Q`` and ``P0`` (with the detector's R, the literal reading of SPEC 5; its
        area state is then sluggish, docs/results_mot17.md). ``"xyah"``: OC-SORT's filter
        runs in ByteTrack's ``[cx, cy, a, h]`` state with ByteTrack's motion model and its
        fixed ``R`` unless the detector's is used (as the released UT-OC-SORT, built on
        mmtracking's filter); ORU replays its virtual path in that state. (``"rescaled"``
        and ``"box_size"``, SORT's noise in the units of the detector's R, were measured
        and removed: docs/trackers.md.)
    relaxation_detections : {"all", "high"}
        Which remaining detections enter the relaxation stage: the high- and low-score
        ones (``"all"``, SPEC 6) or the high-score ones only (``"high"``: BYTE never lets
        a low-score detection re-find a lost track, and neither does this).
    relaxation_max_age : int or None
        Only tracks observed at most this many frames ago take part in relaxation
        (None: every live track, as the paper). A stale last observation, enlarged, grabs
        other people in a crowd.
    relaxation_track_box : {"observation", "prediction"}
        What a track brings to relaxation: its last observed detection, box and
        covariance (``"observation"``, SPEC 3), or its Kalman prediction for this frame
        with the prediction's own covariance (``"prediction"``): the enlarged box then
        follows the motion model and grows with the time the track has been unobserved.
    birth_max_uncertainty : float or None
        A detection whose relative uncertainty (:func:`relative_uncertainty`) exceeds
        this multiple of the running reference may update a track but does not start
        one (None: off). Scale-free: the reference is the geometric mean over the
        sequence's high-score detections so far, so one value transfers between
        detectors whose covariances are calibrated.
    birth_occlusion_exempt : float or None
        With `birth_max_uncertainty`: an uncertain detection is born anyway when at least
        this share of its own area (intersection over its area, in (0, 1]) lies inside
        another detection of the frame or a track's predicted box: its uncertainty is
        explained by occlusion (a person partly hidden in a crowd), not by a false box.
        Isolated uncertain detections stay refused. None: off (the plain gate).
        Scale-free, like the gate. docs/results_mot17.md ("Births in crowds").
    birth_persistence : int or None
        OC-SORT, with `birth_max_uncertainty`: a detection the gate holds back starts a
        *tentative* track instead, as ByteTrack starts every track: on the frame after its
        birth matched only after the other tracks (by IoU, in a last stage), from its first
        match on in every stage (ByteTrack's rule for its unconfirmed tracks; session 18),
        never output, removed at its first miss, and confirmed once matched this many times
        after its birth frame. A person a crowd keeps partly hidden stays uncertain and is
        detected frame after frame; the false boxes the gate is for come and go, and take
        no detection from a confirmed track on the frame after they appear. None: off
        (held back for as long as uncertain). The calibrated OC-SORT uses OC-SORT's
        ``min_hits``, 3 (docs/results_mot17.md, "Births in crowds").
        ByteTrack does not read it (its births are unconfirmed tracks already; longer
        confirmation paid nowhere there, docs/trackers.md).
    measurement_noise_scale : float
        Multiplies the detector's measurement noise (``"jacobian"``/``"released"``) in
        every Kalman update; births' initial covariance and the gates keep it unscaled.
        Default 1 (the covariance as given). A calibrated box error is mostly a bias that
        persists from frame to frame (MOT17: lag-1 correlation 0.87, only 13 % of the error
        variance is new in each frame; docs/results_mot17.md), while the filter treats R as
        white noise: a value below 1 keeps only that share.
    covariance_scale : {"fixed", "online", "online_measurement", "guarded"}
        ``"fixed"``: the detector's R as given (times `measurement_noise_scale`).
        ``"online"``: the tracker calibrates R's scale itself, without labels, from its
        own innovations (:class:`utrack_core.consistency.OnlineNoiseScale`): the NIS of
        confident matches (score > 0.6, IoU >= 0.5 with the prediction) under
        ``H P H^T + c R`` is driven to its chi-square median by one causal, smoothed
        factor ``c`` on R, applied to the Kalman updates, the births' initial covariance
        and the Mahalanobis gate. ``"online_measurement"``: the same with the prior left
        out of the statistic (``z^T (c R)^-1 z``): its estimate is scale-equivariant from
        the first confident matches on (a warm start; only the tracks born before them see
        R unscaled). For a
        covariance model fitted on another detector, or an over- or under-confident
        probabilistic detector (docs/calibration.md). ``"guarded"``: the measurement
        statistic's estimate used only to *shrink* R, by ``min(1, c / 0.25)``
        (``SelfCalibrationConfig.guard``): R as given wherever the innovations are
        consistent with a calibrated R, a smaller one where they say it is several times
        too large (an under-confident model, which costs the fixed filter most); the
        calibrated ByteTrack preset's since session 19. ByteTrack with
        ``measurement_noise="jacobian"``/``"released"`` only: OC-SORT raises.
    refind_gate : float or None
        Occlusion (docs/occlusion.md): an association stage (the last but OC-SORT's one for
        tentative tracks born last frame) between the other tracks left unmatched and the high-score
        detections left over, by the squared Mahalanobis distance under ``H P H^T + R_det``
        of the track's *prediction*, whose ``P`` grows with every unobserved frame (``R_det``:
        see `gate_noise`); pairs above this gate (e.g. ``CHI2_4DOF_95``) are forbidden.
        None: off.
    birth_suppression_gate : float or None
        Occlusion: a high-score detection left over inside some track's ellipse
        (squared Mahalanobis distance at most this, same ``S`` as `refind_gate`) starts
        no track in this frame. The tracks: tracked and lost (ByteTrack's pool), every
        live track (OC-SORT). None: off.
    gate_noise : {"detector", "tracker"}
        The ``R_det`` that `mahalanobis_gate`, `refind_gate` and `birth_suppression_gate`
        add to the track's ``H P H^T``: ``"detector"`` (default), the detection's own
        covariance in the filter's measurement space when it has one, else the tracker's
        fixed R; ``"tracker"``, the tracker's fixed R always. The gates are then
        scale-free: a covariance model of the wrong absolute scale (fitted on another
        detector) does not widen or narrow them (docs/calibration.md, "A covariance model
        of the wrong scale"). The calibrated OC-SORT preset uses ``"tracker"``.
    """

    measurement_noise: TrackerMeasurementNoise = "fixed"
    ellipse_filter: bool = False
    tau1: float = 0.7
    tau2: float = 0.3
    ellipse_rule: EllipseRule = "paper"
    ellipse_prob: float = 0.95
    relaxation: bool = False
    relaxation_min_giou: float = 0.3
    relaxation_score_weighted: bool = False
    greedy_matching: bool = False
    greedy_order: Literal["entropy", "input"] = "entropy"
    mahalanobis_gate: float | None = None
    births_from_relaxed_boxes: bool = False
    ocsort_motion_noise: Literal["sort", "xyah"] = "sort"
    relaxation_detections: Literal["all", "high"] = "all"
    relaxation_max_age: int | None = None
    relaxation_track_box: Literal["observation", "prediction"] = "observation"
    birth_max_uncertainty: float | None = None
    birth_occlusion_exempt: float | None = None
    birth_persistence: int | None = None
    measurement_noise_scale: float = 1.0
    covariance_scale: Literal["fixed", "online", "online_measurement", "guarded"] = "fixed"
    refind_gate: float | None = None
    birth_suppression_gate: float | None = None
    gate_noise: Literal["detector", "tracker"] = "detector"

    def __post_init__(self) -> None:
        if self.covariance_scale not in ("fixed", "online", "online_measurement", "guarded"):
            raise UtrackError(
                "covariance_scale must be 'fixed', 'online', 'online_measurement' or "
                f"'guarded', got {self.covariance_scale!r}"
            )
        if self.measurement_noise not in ("fixed", "jacobian", "released", "scaled", "nsa"):
            raise UtrackError(
                "measurement_noise must be 'fixed', 'jacobian', 'released', 'scaled' or 'nsa', "
                f"got {self.measurement_noise!r}"
            )
        if self.gate_noise not in ("detector", "tracker"):
            raise UtrackError(
                f"gate_noise must be 'detector' or 'tracker', got {self.gate_noise!r}"
            )
        if self.ocsort_motion_noise not in ("sort", "xyah"):
            raise UtrackError(
                f"ocsort_motion_noise must be 'sort' or 'xyah', got {self.ocsort_motion_noise!r}"
            )
        if self.relaxation_detections not in ("all", "high"):
            raise UtrackError(
                "relaxation_detections must be 'all' or 'high', "
                f"got {self.relaxation_detections!r}"
            )
        if self.relaxation_track_box not in ("observation", "prediction"):
            raise UtrackError(
                "relaxation_track_box must be 'observation' or 'prediction', "
                f"got {self.relaxation_track_box!r}"
            )
        age = self.relaxation_max_age
        if age is not None and not (_is_int(age) and age >= 1):
            raise UtrackError(f"relaxation_max_age must be an integer >= 1 or None, got {age!r}")
        bmu = self.birth_max_uncertainty
        if bmu is not None and not (_is_number(bmu) and math.isfinite(bmu) and bmu > 0):
            raise UtrackError(f"birth_max_uncertainty must be positive or None, got {bmu!r}")
        boe = self.birth_occlusion_exempt
        if boe is not None and not (_is_number(boe) and 0.0 < boe <= 1.0):
            raise UtrackError(f"birth_occlusion_exempt must lie in (0, 1] or be None, got {boe!r}")
        bp = self.birth_persistence
        if bp is not None and not (_is_int(bp) and bp >= 1):
            raise UtrackError(f"birth_persistence must be an integer >= 1 or None, got {bp!r}")
        mns = self.measurement_noise_scale
        if not (_is_number(mns) and math.isfinite(mns) and mns > 0):
            raise UtrackError(
                f"measurement_noise_scale must be a finite positive number, got {mns!r}"
            )
        if self.ellipse_rule not in ("paper", "released", "axis_aligned"):
            raise UtrackError(
                "ellipse_rule must be 'paper', 'released' or 'axis_aligned', "
                f"got {self.ellipse_rule!r}"
            )
        if self.greedy_order not in ("entropy", "input"):
            raise UtrackError(
                f"greedy_order must be 'entropy' or 'input', got {self.greedy_order!r}"
            )
        for name in ("tau1", "tau2"):
            value = getattr(self, name)
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise UtrackError(f"{name} must be a finite positive number, got {value!r}")
        if not (_is_number(self.ellipse_prob) and 0.0 < self.ellipse_prob < 1.0):
            raise UtrackError(f"ellipse_prob must lie in (0, 1), got {self.ellipse_prob!r}")
        _check_unit("relaxation_min_giou", self.relaxation_min_giou, low=-1.0)
        gate = self.mahalanobis_gate
        if gate is not None and not (_is_number(gate) and gate > 0):
            raise UtrackError(f"mahalanobis_gate must be positive or None, got {gate!r}")
        for name in ("refind_gate", "birth_suppression_gate"):
            gate = getattr(self, name)
            if gate is not None and not (_is_number(gate) and math.isfinite(gate) and gate > 0):
                raise UtrackError(f"{name} must be a finite positive number or None, got {gate!r}")
        for name in (
            "ellipse_filter", "relaxation", "relaxation_score_weighted", "greedy_matching",
            "births_from_relaxed_boxes",
        ):
            if not isinstance(getattr(self, name), bool):
                raise UtrackError(f"{name} must be a bool, got {getattr(self, name)!r}")

    @property
    def any_enabled(self) -> bool:
        """Whether any extension changes the baseline's behaviour."""
        return (
            self.measurement_noise != "fixed"
            or self.ellipse_filter
            or self.relaxation
            or self.mahalanobis_gate is not None
            or self.births_from_relaxed_boxes
            or self.birth_max_uncertainty is not None
            or self.ocsort_motion_noise == "xyah"
            or self.refind_gate is not None
            or self.birth_suppression_gate is not None
        )

    def inactive_fields(self, tracker: Literal["bytetrack", "ocsort"]) -> dict[str, str]:
        """Fields that change nothing under this configuration, each with what would use it.

        A parameter of a switched-off extension (``tau1`` without ``ellipse_filter``) or of
        the other tracker (``ocsort_motion_noise`` in ByteTrack) is read by no code path,
        whatever its value: the command line refuses a user's value for it rather than
        run as if it had been applied.

        Parameters
        ----------
        tracker : {"bytetrack", "ocsort"}
            The base tracker the configuration belongs to.

        Returns
        -------
        dict of str to str
            Field name -> the setting that would make it count (``"ellipse_filter=true"``).

        Examples
        --------
        >>> sorted(UncertaintyConfig(relaxation=True).inactive_fields("bytetrack"))[:3]
        ['birth_occlusion_exempt', 'birth_persistence', 'covariance_scale']
        """
        out: dict[str, str] = {}
        detector_r = self.measurement_noise in ("jacobian", "released")
        off = {
            "ellipse_filter=true": (("tau1", "tau2", "ellipse_rule"), self.ellipse_filter),
            "ellipse_filter=true, relaxation=true or births_from_relaxed_boxes=true": (
                ("ellipse_prob",),
                self.ellipse_filter or self.relaxation or self.births_from_relaxed_boxes,
            ),
            "relaxation=true": (
                ("relaxation_min_giou", "relaxation_score_weighted", "greedy_matching",
                 "relaxation_detections", "relaxation_max_age", "relaxation_track_box"),
                self.relaxation,
            ),
            "relaxation=true and greedy_matching=true": (
                ("greedy_order",), self.relaxation and self.greedy_matching
            ),
            "birth_max_uncertainty=VALUE": (
                ("birth_occlusion_exempt", "birth_persistence"),
                self.birth_max_uncertainty is not None,
            ),
            "measurement_noise=jacobian (or released)": (
                ("measurement_noise_scale", "covariance_scale"), detector_r
            ),
            "mahalanobis_gate, refind_gate or birth_suppression_gate=VALUE": (
                ("gate_noise",), any(g is not None for g in (
                    self.mahalanobis_gate, self.refind_gate, self.birth_suppression_gate)),
            ),
        }
        for need, (names, used) in off.items():
            if not used:
                out.update(dict.fromkeys(names, need))
        if tracker == "bytetrack":
            out["ocsort_motion_noise"] = "the tracker is OC-SORT (it is OC-SORT's motion model)"
            out["birth_persistence"] = "the tracker is OC-SORT (ByteTrack's births are unconfirmed)"
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class ByteTrackConfig:
    """BYTE hyperparameters (Zhang et al., ECCV 2022).

    Defaults follow ifzhang/ByteTrack ``tools/track.py`` and
    ``yolox/tracker/byte_tracker.py`` (MIT) at commit d1bf019.

    Parameters
    ----------
    high_score_threshold : float
        ``--track_thresh`` 0.6; high detections have ``score > high_score_threshold``.
    low_score_threshold : float
        Literal 0.1; low detections have ``low < score < high`` (both strict).
    new_track_score_margin : float
        ``det_thresh = track_thresh + 0.1``; a new track needs ``score >= det_thresh``.
    first_round_max_cost : float
        ``--match_thresh`` 0.9, on the score-fused ``1 - IoU * score``.
    second_round_max_cost : float
        Literal 0.5, on ``1 - IoU`` (low-score round).
    unconfirmed_max_cost : float
        Literal 0.7 (unconfirmed tracks vs remaining high detections).
    duplicate_max_cost : float
        Literal 0.15 in ``remove_duplicate_stracks``.
    track_buffer : int
        ``--track_buffer`` 30 frames at 30 fps.
    frame_rate : float
        ``frame_rate`` 30; the lost buffer is ``int(frame_rate / 30 * track_buffer)``.
    fuse_score : bool
        ``not --mot20``: fuse scores into the first-round and unconfirmed costs.
    iou_pixel_offset : float
        1.0: ``cython_bbox``'s ``+1`` inclusive-pixel IoU used by the reference.
    class_aware : bool
        Associate only within a class (not in the reference; off for parity).
    solver : {"auto", "lap", "scipy", "numpy"}
        Assignment back-end (see :func:`utrack_core.matching.hungarian`); ``"auto"`` takes
        the fastest installed. Only ``lap`` reproduces the reference's tie-breaking.
    backend : {"auto", "numpy", "numba"}
        Implementation of the numeric kernels (Kalman steps, overlaps, ellipses):
        ``"numpy"`` uses array expressions; ``"numba"`` (optional package ``numba``)
        compiles them in this process, in the foreground, on first use (about 30 s for
        every kernel on a fresh installation), caching the compiled code in
        ``NUMBA_CACHE_DIR`` or the user cache directory, never in the package;
        ``"auto"`` is ``"numpy"`` unless the environment variable ``UTRACK_BACKEND``
        names one, whatever is installed or cached. Constructing or running a tracker
        starts no process and writes no other file. Same output type and results to
        rounding on both (docs/speed.md).
    uncertainty : UncertaintyConfig
        The UncertaintyTrack extensions (all off by default).
    """

    high_score_threshold: float = 0.6
    low_score_threshold: float = 0.1
    new_track_score_margin: float = 0.1
    first_round_max_cost: float = 0.9
    second_round_max_cost: float = 0.5
    unconfirmed_max_cost: float = 0.7
    duplicate_max_cost: float = 0.15
    track_buffer: int = 30
    frame_rate: float = 30.0
    fuse_score: bool = True
    iou_pixel_offset: float = 1.0
    class_aware: bool = False
    solver: Literal["auto", "lap", "scipy", "numpy"] = "auto"
    backend: Literal["auto", "numpy", "numba"] = "auto"
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)

    def __post_init__(self) -> None:
        _check_solver(self.solver)
        _check_backend(self.backend)
        for name in ("low_score_threshold", "high_score_threshold"):
            if not _is_number(getattr(self, name)):
                raise UtrackError(f"{name} must be a number, got {getattr(self, name)!r}")
        if not 0.0 <= self.low_score_threshold < self.high_score_threshold <= 1.0:
            raise UtrackError(
                "need 0 <= low_score_threshold < high_score_threshold <= 1, "
                f"got {self.low_score_threshold} and {self.high_score_threshold}"
            )
        _check_unit("new_track_score_margin", self.new_track_score_margin)
        for name in ("first_round_max_cost", "second_round_max_cost", "unconfirmed_max_cost",
                     "duplicate_max_cost"):
            v = getattr(self, name)
            if not (_is_number(v) and 0.0 < v <= 2.0):
                raise UtrackError(f"{name} must lie in (0, 2], got {v!r}")
        if not (_is_int(self.track_buffer) and self.track_buffer >= 0):
            raise UtrackError(f"track_buffer must be a non-negative int, got {self.track_buffer!r}")
        _check_frame_rate(self.frame_rate)
        off = self.iou_pixel_offset
        if not (_is_number(off) and math.isfinite(off) and off >= 0):
            raise UtrackError(f"iou_pixel_offset must be a finite number >= 0, got {off!r}")
        for name in ("fuse_score", "class_aware"):
            if not isinstance(getattr(self, name), bool):
                raise UtrackError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if not isinstance(self.uncertainty, UncertaintyConfig):
            raise UtrackError(
                f"uncertainty must be an UncertaintyConfig, got {type(self.uncertainty).__name__}"
            )

    @property
    def max_time_lost(self) -> int:
        """Frames a lost track is kept: ``int(frame_rate / 30 * track_buffer)``."""
        return int(self.frame_rate / 30.0 * self.track_buffer)

    @property
    def new_track_threshold(self) -> float:
        """``det_thresh = high_score_threshold + new_track_score_margin``."""
        return self.high_score_threshold + self.new_track_score_margin


@dataclass(frozen=True, slots=True, kw_only=True)
class OCSORTConfig:
    """OC-SORT hyperparameters (Cao et al., CVPR 2023).

    Defaults follow noahcao/OC_SORT ``utils/args.py`` and the ``OCSort`` constructor as
    its MOT17 evaluator builds it (``trackers/ocsort_tracker/ocsort.py``, MIT).

    Parameters
    ----------
    det_threshold : float
        ``--track_thresh`` 0.6; detections with ``score > det_threshold`` are associated.
    low_score_threshold : float
        Literal 0.1: lower bound of the BYTE stage's detections.
    iou_threshold : float
        ``--iou_thresh`` 0.3.
    delta_t : int
        ``--deltat`` 3: observation gap used for the velocity direction (OCM).
    inertia : float
        ``--inertia`` 0.2: weight of the direction-consistency cost.
    max_age : int
        ``max_age`` 30: frames without update before a track is removed.
    min_hits : int
        ``min_hits`` 3: updates before a track is output.
    use_byte : bool
        ``--use_byte`` False: the optional BYTE stage with low-score detections.
    frame_rate : float
        Frame rate the ``max_age`` refers to (30); ``max_age`` is scaled by
        ``frame_rate / 30`` only when `scale_max_age_with_frame_rate` is set.
    scale_max_age_with_frame_rate : bool
        Off in the reference.
    class_aware : bool
        Associate only within a class (not in the reference).
    solver : {"auto", "lap", "scipy", "numpy"}
        Assignment back-end; ``"auto"`` takes the fastest installed.
    backend : {"auto", "numpy", "numba"}
        Implementation of the numeric kernels, as in :class:`ByteTrackConfig`.
    uncertainty : UncertaintyConfig
        The UncertaintyTrack extensions (all off by default).
    """

    det_threshold: float = 0.6
    low_score_threshold: float = 0.1
    iou_threshold: float = 0.3
    delta_t: int = 3
    inertia: float = 0.2
    max_age: int = 30
    min_hits: int = 3
    use_byte: bool = False
    frame_rate: float = 30.0
    scale_max_age_with_frame_rate: bool = False
    class_aware: bool = False
    solver: Literal["auto", "lap", "scipy", "numpy"] = "auto"
    backend: Literal["auto", "numpy", "numba"] = "auto"
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)

    def __post_init__(self) -> None:
        _check_solver(self.solver)
        _check_backend(self.backend)
        _check_unit("det_threshold", self.det_threshold)
        _check_unit("low_score_threshold", self.low_score_threshold)
        if self.low_score_threshold >= self.det_threshold:
            raise UtrackError(
                f"low_score_threshold ({self.low_score_threshold}) must be below "
                f"det_threshold ({self.det_threshold})"
            )
        _check_unit("iou_threshold", self.iou_threshold)
        for name in ("delta_t", "max_age", "min_hits"):
            v = getattr(self, name)
            if not (_is_int(v) and v >= (1 if name == "delta_t" else 0)):
                raise UtrackError(f"{name} must be a non-negative int (delta_t >= 1), got {v!r}")
        if not (_is_number(self.inertia) and math.isfinite(self.inertia) and self.inertia >= 0):
            raise UtrackError(f"inertia must be a finite number >= 0, got {self.inertia!r}")
        _check_frame_rate(self.frame_rate)
        for name in ("use_byte", "scale_max_age_with_frame_rate", "class_aware"):
            if not isinstance(getattr(self, name), bool):
                raise UtrackError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if not isinstance(self.uncertainty, UncertaintyConfig):
            raise UtrackError(
                f"uncertainty must be an UncertaintyConfig, got {type(self.uncertainty).__name__}"
            )

    @property
    def effective_max_age(self) -> int:
        """``max_age``, scaled by ``frame_rate / 30`` when that option is on."""
        if self.scale_max_age_with_frame_rate:
            return int(self.frame_rate / 30.0 * self.max_age)
        return self.max_age


def _field_types(cls: type[Any]) -> dict[str, Any]:
    return typing.get_type_hints(cls)


#: The official command-line / constructor names of ByteTrack (ifzhang/ByteTrack
#: ``tools/track.py``) and OC-SORT (noahcao/OC_SORT ``utils/args.py``, ``OCSort(...)``),
#: accepted as aliases of our field names by :func:`resolve_key`.
KEY_ALIASES: dict[str, dict[str, str]] = {
    "ByteTrackConfig": {
        "track_thresh": "high_score_threshold",
        "match_thresh": "first_round_max_cost",
    },
    "OCSORTConfig": {
        "track_thresh": "det_threshold",
        "det_thresh": "det_threshold",
        "iou_thresh": "iou_threshold",
        "deltat": "delta_t",
        "asso_thresh": "iou_threshold",
    },
}

#: Official names that have no single field, with what to do instead.
_KEY_HINTS: dict[str, dict[str, str]] = {
    "ByteTrackConfig": {
        "det_thresh": "ByteTrack derives det_thresh = track_thresh + new_track_score_margin; "
        "set high_score_threshold and/or new_track_score_margin",
        "mot20": "ByteTrack's --mot20 is fuse_score=false",
        "min_box_area": "the output filter is the option --min-box-area of utrack track",
        "aspect_ratio_thresh": "the reference's aspect-ratio output filter is not a tracker "
        "setting",
    },
    "OCSORTConfig": {
        "min_box_area": "the output filter is the option --min-box-area of utrack track",
        "asso": "only IoU association (iou_threshold) is implemented",
    },
}


#: Keys of one tracker and the key of the other tracker that means the same.
_SAME_MEANING: dict[str, str] = {
    "max_age": "track_buffer",
    "track_buffer": "max_age",
    "det_threshold": "high_score_threshold",
    "high_score_threshold": "det_threshold",
    "iou_threshold": "first_round_max_cost (on 1 - IoU)",
}


def config_keys(cls: type[Any], prefix: str = "") -> list[str]:
    """Every settable key of a config class, nested ones dotted (``uncertainty.tau1``).

    Examples
    --------
    >>> [k for k in config_keys(OCSORTConfig) if k.startswith("uncertainty.t")]
    ['uncertainty.tau1', 'uncertainty.tau2']
    """
    hints = _field_types(cls)
    out: list[str] = []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out.extend(config_keys(hint, f"{prefix}{f.name}."))
        else:
            out.append(f"{prefix}{f.name}")
    return out


def unknown_key_message(
    kind: str, key: str, valid: Sequence[str], aliases: Mapping[str, str] | None = None
) -> str:
    """One line for an unknown key: close matches ("did you mean"), then the valid keys.

    Parameters
    ----------
    kind : str
        What the keys belong to (e.g. ``"ByteTrackConfig"``).
    key : str
        The key as given.
    valid : sequence of str
        The valid keys (dotted for nested ones).
    aliases : mapping, optional
        Accepted other names and the key each stands for.

    Returns
    -------
    str

    Examples
    --------
    >>> unknown_key_message("X", "treshold", ["threshold", "buffer"]).split(";")[0]
    "unknown X key 'treshold'"
    """
    import difflib

    aliases = dict(aliases or {})
    leaf = key.rsplit(".", 1)[-1]
    nested = [v for v in valid if v.rsplit(".", 1)[-1] == leaf and v != key]
    pool = list(valid) + list(aliases)
    close = nested + [
        c for c in difflib.get_close_matches(key, pool, n=3, cutoff=0.6) if c not in nested
    ]
    if not close and "." in key:
        close = list(difflib.get_close_matches(leaf, pool, n=3, cutoff=0.6))
    shown = [f"{c!r} (= {aliases[c]})" if c in aliases else repr(c) for c in close[:3]]
    hint = f"; did you mean {' or '.join(shown)}?" if shown else ""
    names = f"; valid keys: {', '.join(valid)}"
    if aliases:
        names += f"; official names also accepted: {', '.join(sorted(aliases))}"
    return f"unknown {kind} key {key!r}{hint}{names}"


def resolve_key(cls: type[Any], key: str) -> str:
    """Return the field path a (possibly dotted or official) key of `cls` names.

    The one check behind ``--set`` and config files: accepts the field names, dotted
    nested names (``uncertainty.tau1``) and the official ByteTrack/OC-SORT names of
    :data:`KEY_ALIASES` (``track_thresh``, ``match_thresh``, ``det_thresh``, ...).

    Parameters
    ----------
    cls : type
        A config dataclass.
    key : str
        The key as given.

    Returns
    -------
    str
        The canonical dotted key.

    Raises
    ------
    UtrackError
        For an unknown key: one line with close matches and every valid key.

    Examples
    --------
    >>> resolve_key(ByteTrackConfig, "track_thresh")
    'high_score_threshold'
    >>> resolve_key(OCSORTConfig, "uncertainty.tau1")
    'uncertainty.tau1'
    """
    valid = config_keys(cls)
    aliases = KEY_ALIASES.get(cls.__name__, {})
    if key in valid or any(v.startswith(key + ".") for v in valid):
        return key
    if key.split(".", 1)[0] in valid:
        return key  # a sub-key of a plain field: _replace_path says it has none
    if key in aliases:
        return aliases[key]
    hint = _KEY_HINTS.get(cls.__name__, {}).get(key)
    if hint is not None:
        raise UtrackError(f"{cls.__name__} key {key!r} has no single field: {hint}")
    for other in (ByteTrackConfig, OCSORTConfig):
        if other is not cls and key in config_keys(other):
            same = _SAME_MEANING.get(key)
            instead = f"; the {cls.__name__} equivalent is {same!r}" if same else ""
            raise UtrackError(
                f"{key!r} is a key of {other.__name__}, not of {cls.__name__}{instead}; "
                f"valid keys: {', '.join(valid)}"
            )
    raise UtrackError(unknown_key_message(cls.__name__, key, valid, aliases))


def config_from_mapping(cls: type[C], data: Mapping[str, Any]) -> C:
    """Build a config dataclass from a (nested) mapping, rejecting unknown keys.

    Parameters
    ----------
    cls : type
        A config dataclass such as :class:`ByteTrackConfig`.
    data : mapping
        Field values; nested config fields take nested mappings.

    Returns
    -------
    An instance of `cls`.

    Raises
    ------
    UtrackError
        On unknown keys or invalid values.

    Examples
    --------
    >>> config_from_mapping(ByteTrackConfig, {"track_buffer": 60}).track_buffer
    60
    """
    if not dataclasses.is_dataclass(cls):
        raise UtrackError(f"{cls!r} is not a config dataclass")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    resolved: dict[str, Any] = {k: v for k, v in data.items() if k in names}
    for key in unknown:
        try:
            target = resolve_key(cls, key)
        except UtrackError as exc:
            raise UtrackError(
                f"unknown {cls.__name__} keys: {unknown}; " + str(exc).split("; ", 1)[-1]
            ) from None
        if "." in target or target in resolved:
            raise UtrackError(f"{cls.__name__} key {key!r} stands for {target!r}, given twice")
        resolved[target] = data[key]
    hints = _field_types(cls)
    kwargs: dict[str, Any] = {}
    for key, value in resolved.items():
        hint = hints[key]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = config_from_mapping(hint, value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise UtrackError(f"invalid {cls.__name__}: {exc}") from None


def config_to_dict(config: Any) -> dict[str, Any]:
    """Return a nested plain-dict view of a config (for reports and JSON).

    Parameters
    ----------
    config : dataclass instance
        E.g. a :class:`ByteTrackConfig`.

    Returns
    -------
    dict
        Field names to values, nested configs as nested dicts;
        ``config_from_mapping(type(config), config_to_dict(config)) == config``.

    Examples
    --------
    >>> config_to_dict(ByteTrackConfig())["uncertainty"]["tau1"]
    0.7
    """
    return dataclasses.asdict(config)


def _coerce(text: str, hint: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if text.lower() in ("none", "null") and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(text, arg, key)
            except UtrackError as exc:
                errors.append(str(exc))
        raise UtrackError(f"cannot parse {key}={text!r}: " + "; ".join(errors))
    if origin is Literal:
        if text not in args:
            raise UtrackError(f"{key} must be one of {list(args)}, got {text!r}")
        return text
    if hint is bool:
        low = text.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise UtrackError(f"{key} must be a boolean (true/false), got {text!r}")
    if hint is int:
        try:
            return int(text)
        except ValueError:
            raise UtrackError(f"{key} must be an integer, got {text!r}") from None
    if hint is float:
        try:
            return float(text)
        except ValueError:
            raise UtrackError(f"{key} must be a number, got {text!r}") from None
    if hint is str:
        return text
    raise UtrackError(f"{key} cannot be set from the command line")


def apply_overrides(config: C, overrides: Sequence[str]) -> C:
    """Apply ``key=value`` strings (dotted keys for nested configs) to a frozen config.

    Parameters
    ----------
    config : dataclass instance
        The base configuration.
    overrides : sequence of str
        E.g. ``["track_buffer=60", "uncertainty.tau1=0.6"]``.

    Returns
    -------
    A new config of the same type.

    Raises
    ------
    UtrackError
        On a malformed item, an unknown key or a value of the wrong type.

    Examples
    --------
    >>> apply_overrides(ByteTrackConfig(), ["uncertainty.relaxation=true"]).uncertainty.relaxation
    True
    """
    for item in overrides:
        if "=" not in item:
            raise UtrackError(f"override {item!r} must look like KEY=VALUE")
        key, text = item.split("=", 1)
        path = resolve_key(type(config), key.strip()).split(".")
        config = _replace_path(config, path, text.strip(), key.strip())
    return config


def _replace_path(obj: Any, path: list[str], text: str, full_key: str) -> Any:
    names = {f.name for f in dataclasses.fields(obj)}
    head = path[0]
    if head not in names:
        raise UtrackError(
            f"unknown {type(obj).__name__} key {full_key!r}; valid keys: {sorted(names)}"
        )
    hint = _field_types(type(obj))[head]
    if len(path) > 1:
        child = getattr(obj, head)
        if not dataclasses.is_dataclass(child):
            raise UtrackError(f"{head!r} has no sub-keys (in {full_key!r})")
        value = _replace_path(child, path[1:], text, full_key)
    else:
        value = _coerce(text, hint, full_key)
    return dataclasses.replace(obj, **{head: value})

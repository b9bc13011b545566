"""Ready-made configurations: the baselines and UncertaintyTrack as published.

Thresholds are those of the UncertaintyTrack paper (Lee & Waslander, arXiv 2402.12303,
Sec. V): ``tau1 / tau2`` = 0.7 / 0.3 (ByteTrack) and 0.6 / 0.3 (OC-SORT) on MOT17,
0.65 / 0.3 for both on BDD100K. ``released=True`` switches every behaviour in which the
authors' released code (TRAILab/UncertaintyTrack) differs from the paper to the released
one (SPEC sections 2-7).

``variant="calibrated"`` is this project's UncertaintyTrack for *calibrated* covariances
(learned with ``utrack calibrate``, or a probabilistic detector whose ellipses cover close
to their nominal rate). With such covariances the paper's ellipse filter drops true
detections and its relaxation stage re-finds lost tracks on low-score boxes
(docs/results_mot17.md); the calibrated variant keeps what pays and uses the uncertainty
where it does not cost detections: an uncertain detection may update a track but does not
start one (OC-SORT's starts a tentative track, shown once confirmed by ``min_hits`` matches;
OC-SORT also re-finds lost tracks by their grown covariance; ByteTrack's Kalman filter
guards the covariances' scale online). Its
settings were chosen on MOT17 half-val, with leave-one-sequence-out covariances and (OC-SORT's
births and re-find stage) with covariances fitted on each sequence's own first half too;
MOT15 and PETS09 check that they transfer (docs/results_mot17.md; session 17 compared its
OC-SORT candidates on MOT15 as well, so MOT15 is no clean hold-out for that choice). The
scale guard (session 19) ties on MOT17 and was chosen for the transfer to another
detector's covariance model (MOT17 with a model fitted on MOT15).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal, overload

from .config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
from .costs import CHI2_4DOF_95
from .errors import UtrackError

__all__ = [
    "CALIBRATED_BIRTH_MAX_UNCERTAINTY",
    "PAPER_THRESHOLDS",
    "VARIANTS",
    "baseline",
    "uncertaintytrack",
]

TrackerName = Literal["bytetrack", "ocsort"]
DatasetName = Literal["mot17", "bdd100k"]
Variant = Literal["paper", "calibrated"]
#: The UncertaintyTrack variants :func:`uncertaintytrack` builds.
VARIANTS: tuple[str, ...] = ("paper", "calibrated")

#: ``birth_max_uncertainty`` of the calibrated variant per tracker, chosen on MOT17 half-val
#: (leave-one-sequence-out covariances) from {1.25, 1.5, 1.75, 2, 2.5}
#: (benchmarks/calibrated_variant.py). OC-SORT's births need three hits to be shown and
#: gain more from the gate; ByteTrack's lose more true tracks to a tight one.
CALIBRATED_BIRTH_MAX_UNCERTAINTY: dict[str, float] = {"bytetrack": 2.0, "ocsort": 1.5}

#: ``(tau1, tau2)`` per (tracker, dataset), from the paper.
PAPER_THRESHOLDS: dict[tuple[str, str], tuple[float, float]] = {
    ("bytetrack", "mot17"): (0.7, 0.3),
    ("ocsort", "mot17"): (0.6, 0.3),
    ("bytetrack", "bdd100k"): (0.65, 0.3),
    ("ocsort", "bdd100k"): (0.65, 0.3),
}


def _check(tracker: str, dataset: str) -> None:
    if tracker not in ("bytetrack", "ocsort"):
        raise UtrackError(f"tracker must be 'bytetrack' or 'ocsort', got {tracker!r}")
    if dataset not in ("mot17", "bdd100k"):
        raise UtrackError(f"dataset must be 'mot17' or 'bdd100k', got {dataset!r}")


@overload
def baseline(tracker: Literal["bytetrack"], dataset: DatasetName = ...) -> ByteTrackConfig: ...
@overload
def baseline(tracker: Literal["ocsort"], dataset: DatasetName = ...) -> OCSORTConfig: ...
def baseline(
    tracker: TrackerName, dataset: DatasetName = "mot17"
) -> ByteTrackConfig | OCSORTConfig:
    """Return the official baseline configuration.

    Parameters
    ----------
    tracker : {"bytetrack", "ocsort"}
        Which tracker.
    dataset : {"mot17", "bdd100k"}
        ``"bdd100k"`` turns on class-aware association (8 classes); everything else keeps
        the official MOT17 values.

    Returns
    -------
    ByteTrackConfig or OCSORTConfig

    Examples
    --------
    >>> baseline("bytetrack").first_round_max_cost
    0.9
    """
    _check(tracker, dataset)
    multi_class = dataset == "bdd100k"
    if tracker == "bytetrack":
        return ByteTrackConfig(class_aware=multi_class)
    return OCSORTConfig(class_aware=multi_class)


@overload
def uncertaintytrack(
    tracker: Literal["bytetrack"] = ...,
    dataset: DatasetName = ...,
    *,
    released: bool = ...,
    variant: Variant = ...,
) -> ByteTrackConfig: ...
@overload
def uncertaintytrack(
    tracker: Literal["ocsort"],
    dataset: DatasetName = ...,
    *,
    released: bool = ...,
    variant: Variant = ...,
) -> OCSORTConfig: ...
def uncertaintytrack(
    tracker: TrackerName = "bytetrack",
    dataset: DatasetName = "mot17",
    *,
    released: bool = False,
    variant: Variant = "paper",
) -> ByteTrackConfig | OCSORTConfig:
    """UncertaintyTrack on top of ByteTrack or OC-SORT.

    Parameters
    ----------
    tracker : {"bytetrack", "ocsort"}
        The base tracker.
    dataset : {"mot17", "bdd100k"}
        Selects the paper's ``tau1 / tau2`` (and class-aware association on BDD100K).
    released : bool, keyword-only
        ``variant="paper"`` only. Reproduce the authors' released code where it differs
        from the paper: KF noise ``"released"``, ellipse rule ``"released"``, greedy order
        ``"input"``, OC-SORT's score-weighted GIoU and, for OC-SORT on MOT17, no
        relaxation stage but births from enlarged boxes.
    variant : {"paper", "calibrated"}, keyword-only
        ``"paper"``: the four extensions with the paper's values (SPEC 2-7).
        ``"calibrated"``: for calibrated covariances. ByteTrack: the covariance Kalman
        filter (``measurement_noise="jacobian"``) with its scale guarded online
        (``covariance_scale="guarded"``: R shrunk where the innovations read it as more
        than four times too large; as given elsewhere) and births gated by relative
        uncertainty (``birth_max_uncertainty=2.0``); no ellipse filter, no relaxation.
        OC-SORT: SORT's own Kalman filter (in ``[cx, cy, s, r]`` the detector covariance
        costs identities, with SORT's or size-scaled motion noise) and the birth
        gate at 1.5, whose held-back detections start tentative tracks (matched last on
        the frame after their birth, then in every stage), confirmed by ``min_hits`` (3)
        matches (``birth_persistence``); lost tracks re-found by the
        Mahalanobis distance under their grown covariance (``refind_gate``: the
        chi-square(4) 95 % quantile, with SORT's R: ``gate_noise="tracker"``).

    Returns
    -------
    ByteTrackConfig or OCSORTConfig
        Pass it to ``ByteTrack(config)`` or ``OCSORT(config)``.

    Examples
    --------
    >>> cfg = uncertaintytrack("ocsort", "mot17")
    >>> cfg.uncertainty.tau1, cfg.uncertainty.relaxation
    (0.6, True)
    >>> uncertaintytrack("ocsort", variant="calibrated").uncertainty.birth_max_uncertainty
    1.5
    """
    _check(tracker, dataset)
    if variant not in VARIANTS:
        raise UtrackError(f"variant must be one of {list(VARIANTS)}, got {variant!r}")
    if variant == "calibrated":
        if released:
            raise UtrackError("released=True reproduces the paper's code: use variant='paper'")
        return replace(baseline(tracker, dataset), uncertainty=_calibrated(tracker))
    tau1, tau2 = PAPER_THRESHOLDS[(tracker, dataset)]
    unc = UncertaintyConfig(
        measurement_noise="released" if released else "jacobian",
        ellipse_filter=True,
        tau1=tau1,
        tau2=tau2,
        ellipse_rule="released" if released else "paper",
        relaxation=True,
        relaxation_min_giou=0.3,
        greedy_matching=True,
        greedy_order="input" if released else "entropy",
    )
    if released and tracker == "ocsort":
        unc = replace(unc, relaxation_score_weighted=True)
        if dataset == "mot17":
            unc = replace(unc, relaxation=False, births_from_relaxed_boxes=True)
    base = baseline(tracker, dataset)
    return replace(base, uncertainty=unc)


def _calibrated(tracker: str) -> UncertaintyConfig:
    """Return the calibrated variant's extensions (see :func:`uncertaintytrack`)."""
    gate = CALIBRATED_BIRTH_MAX_UNCERTAINTY[tracker]
    if tracker == "ocsort":
        # An uncertain detection starts a tentative track (ByteTrack's unconfirmed rule,
        # session 18), confirmed by min_hits (3) matches; lost tracks are re-found inside
        # their grown covariance at the chi-square(4) 95 % gate, with SORT's own R: nothing
        # depends on the covariances' absolute scale (session 17, docs/occlusion.md).
        return UncertaintyConfig(birth_max_uncertainty=gate,
                                 birth_persistence=OCSORTConfig().min_hits,
                                 refind_gate=CHI2_4DOF_95, gate_noise="tracker")
    # The detector's R, shrunk where its own innovations read it as several times too large
    # (a covariance model carried to a more precise detector; session 19).
    return UncertaintyConfig(measurement_noise="jacobian", birth_max_uncertainty=gate,
                             covariance_scale="guarded")

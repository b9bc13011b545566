"""Paired sequence bootstrap: recombination, intervals, determinism, errors, real scores."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.eval import ClassResult, EvaluationResult, TrackingScores
from utrack_core.eval.significance import BOOTSTRAP_METRICS, paired_bootstrap, recombine

ZERO = TrackingScores(**dict.fromkeys((f.name for f in dataclasses.fields(TrackingScores)), 0))


def _seq(gt: int, fp: int, fn: int, ids: int, idtp: int, idfp: int, idfn: int,
         det_a: float = 50.0, ass_a: float = 60.0, det_re: float = 70.0) -> TrackingScores:
    mota = 100.0 * (1 - (fn + fp + ids) / gt)
    idf1 = 100.0 * 2 * idtp / (2 * idtp + idfp + idfn)
    return dataclasses.replace(
        ZERO, GT_Dets=gt, Dets=gt - fn + fp, TP=gt - fn, FP=fp, FN=fn, IDs=ids, IDTP=idtp,
        IDFP=idfp, IDFN=idfn, MOTA=mota, IDF1=idf1, DetA=det_a, AssA=ass_a, DetRe=det_re,
        HOTA=float(np.sqrt(det_a * ass_a)),
    )


def _result(seqs: dict[str, TrackingScores], combined: TrackingScores | None = None
            ) -> EvaluationResult:
    comb = combined if combined is not None else next(iter(seqs.values()))
    return EvaluationResult(
        benchmark="MOT17", classes=("pedestrian",), combined=comb, sequences=seqs,
        per_class={"pedestrian": ClassResult(combined=comb, sequences=seqs)},
        averaged_classes=("pedestrian",),
    )


SEQS = {
    "A": _seq(1000, 50, 100, 10, 800, 120, 200),
    "B": _seq(400, 30, 60, 4, 300, 50, 100),
    "C": _seq(2500, 200, 300, 30, 2000, 400, 500),
}


def test_count_metrics_recombine_exactly() -> None:
    s = list(SEQS.values())
    gt, fp, fn, ids = 3900, 280, 460, 44
    idtp, idfp, idfn = 3100, 570, 800
    assert recombine(s, "IDs")[0] == ids
    assert recombine(s, "MOTA")[0] == pytest.approx(100 * (1 - (fn + fp + ids) / gt))
    assert recombine(s, "IDF1")[0] == pytest.approx(100 * 2 * idtp / (2 * idtp + idfp + idfn))
    # A sequence drawn twice counts twice.
    w = np.array([[2.0, 0.0, 0.0]])
    assert recombine(s, "IDF1", w)[0] == pytest.approx(s[0].IDF1)
    assert recombine(s, "IDs", w)[0] == 20


def test_hota_family_of_one_sequence_is_its_own() -> None:
    s = list(SEQS.values())
    only_b = np.array([[0.0, 3.0, 0.0]])
    assert recombine(s, "DetA", only_b)[0] == pytest.approx(50.0)
    assert recombine(s, "AssA", only_b)[0] == pytest.approx(60.0)
    assert recombine(s, "HOTA", only_b)[0] == pytest.approx(np.sqrt(50.0 * 60.0))


def test_identical_trackers_differ_by_nothing() -> None:
    r = _result(SEQS)
    out = paired_bootstrap(r, r, metrics=list(BOOTSTRAP_METRICS), n_resamples=200)
    for d in out.values():
        assert d.difference == 0.0
        assert d.ci_low == d.ci_high == 0.0
        assert d.prob_better == 0.5
        assert d.sequences_better == d.sequences_worse == 0


def test_better_everywhere_is_better_in_every_resample() -> None:
    base = _result(SEQS, combined=_seq(3900, 280, 460, 44, 3100, 570, 800))
    better = {k: _seq(v.GT_Dets, v.FP, v.FN, v.IDs - 2, v.IDTP + 50, v.IDFP - 20, v.IDFN - 30)
              for k, v in SEQS.items()}
    cand = _result(better, combined=_seq(3900, 280, 460, 38, 3250, 510, 710))
    out = paired_bootstrap(cand, base, metrics=("IDF1", "IDs", "MOTA"), n_resamples=500)
    assert out["IDs"].difference == -6
    assert out["IDs"].lower_is_better
    assert out["IDs"].prob_better == 1.0 and out["IDs"].ci_high < 0
    assert out["IDF1"].prob_better == 1.0 and out["IDF1"].ci_low > 0
    assert out["IDF1"].sequences_better == 3
    assert out["MOTA"].ci_low > 0
    assert out["IDs"].per_sequence == {"A": -2.0, "B": -2.0, "C": -2.0}
    assert "better on 3/3 sequences" in out["IDF1"].describe()


def test_mixed_results_straddle_zero_and_seed_reproduces() -> None:
    base = _result(SEQS)
    mixed = dict(SEQS)
    mixed["A"] = _seq(1000, 50, 100, 2, 800, 120, 200)  # 8 fewer switches here
    mixed["C"] = _seq(2500, 200, 300, 40, 2000, 400, 500)  # 10 more there
    cand = _result(mixed)
    a = paired_bootstrap(cand, base, metrics=("IDs",), n_resamples=1000, seed=3)["IDs"]
    b = paired_bootstrap(cand, base, metrics=("IDs",), n_resamples=1000, seed=3)["IDs"]
    assert a == b
    assert a.ci_low < 0 < a.ci_high
    assert 0.0 < a.prob_better < 1.0
    assert (a.sequences_better, a.sequences_worse) == (1, 1)


def test_errors_say_what() -> None:
    r = _result(SEQS)
    other = _result({k: v for k, v in SEQS.items() if k != "C"} | {"D": SEQS["C"]})
    msg = r"only in the candidate \['C'\].*only in the baseline \['D'\]"
    with pytest.raises(UtrackError, match=msg):
        paired_bootstrap(r, other)
    with pytest.raises(UtrackError, match="unknown metric 'HOTTA'"):
        paired_bootstrap(r, r, metrics=("HOTTA",))
    with pytest.raises(UtrackError, match="n_resamples"):
        paired_bootstrap(r, r, n_resamples=10)
    with pytest.raises(UtrackError, match="confidence"):
        paired_bootstrap(r, r, confidence=1.5)
    one = _result({"A": SEQS["A"]})
    with pytest.raises(UtrackError, match="at least 2 sequences"):
        paired_bootstrap(one, one)
    with pytest.raises(UtrackError, match="no class 'car'"):
        paired_bootstrap(r, r, class_name="car")


@pytest.mark.parity
def test_recombination_tracks_trackeval_on_real_scores(reference_dir: Path) -> None:
    from utrack_core.eval import evaluate_mot_challenge

    gt = reference_dir / "gt_val_half"
    byte = evaluate_mot_challenge(gt, reference_dir / "bytetrack_plain")
    oc = evaluate_mot_challenge(gt, reference_dir / "ocsort_plain")
    for res in (byte, oc):
        seqs = list(res.sequences.values())
        for name in ("IDF1", "MOTA", "IDs"):
            assert recombine(seqs, name)[0] == pytest.approx(getattr(res.combined, name))
        for name, tol in (("HOTA", 0.15), ("DetA", 0.2), ("AssA", 0.6)):
            assert abs(recombine(seqs, name)[0] - getattr(res.combined, name)) < tol, name
    out = paired_bootstrap(byte, oc, metrics=("HOTA", "IDF1"), n_resamples=2000)
    want = byte.combined.HOTA - oc.combined.HOTA
    assert out["HOTA"].difference == pytest.approx(want)
    approx = recombine(list(byte.sequences.values()), "HOTA")[0] - recombine(
        list(oc.sequences.values()), "HOTA")[0]
    assert abs(approx - want) < 0.05
    assert out["HOTA"].ci_low < want < out["HOTA"].ci_high


def test_recombine_checks_its_weights():
    s = list(SEQS.values())
    with pytest.raises(UtrackError, match=r"weights must have shape \(B, 3\).*got \(1, 2\)"):
        recombine(s, "IDF1", np.ones((1, 2)))
    with pytest.raises(UtrackError, match="at least one sequence"):
        recombine([], "IDF1")
    with pytest.raises(UtrackError, match="unknown metric"):
        recombine(s, "hota")

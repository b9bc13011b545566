"""Cross-validated choice of tracker settings (utrack_core.tuning) on hand-made scores."""

from __future__ import annotations

import dataclasses

import pytest

from utrack_core.errors import UtrackError
from utrack_core.eval.results import TrackingScores
from utrack_core.presets import uncertaintytrack
from utrack_core.tuning import (
    OBJECTIVES,
    calibrated_candidates,
    cross_validate,
    objective_value,
    pool_scores,
)


def sc(hota=50.0, gt=100, fp=0, fn=0, ids=0, idtp=80, idfp=10, idfn=10) -> TrackingScores:
    fields = {f.name: 0 for f in dataclasses.fields(TrackingScores)}
    fields.update(HOTA=hota, GT_Dets=gt, FP=fp, FN=fn, IDs=ids, IDTP=idtp, IDFP=idfp, IDFN=idfn)
    return TrackingScores(**fields)


def test_pool_scores_sums_counts_and_weights_hota_by_ground_truth():
    p = pool_scores([sc(hota=60.0, gt=100, fp=5, fn=10, ids=5, idtp=80, idfp=10, idfn=20),
                     sc(hota=30.0, gt=300, fp=15, fn=30, ids=0, idtp=270, idfp=30, idfn=30)])
    assert p["HOTA"] == pytest.approx((60 * 100 + 30 * 300) / 400)
    assert p["MOTA"] == pytest.approx(100 * (1 - (40 + 20 + 5) / 400))
    assert p["IDF1"] == pytest.approx(100 * 2 * 350 / (2 * 350 + 40 + 50))
    assert (p["FP"], p["FN"], p["IDs"], p["GT_Dets"]) == (20, 40, 5, 400)
    with pytest.raises(UtrackError, match="at least one sequence"):
        pool_scores([])


def test_objective_value():
    p = {"HOTA": 60.0, "IDF1": 70.0, "MOTA": 75.0}
    assert objective_value(p, "hota+idf1") == 130.0
    assert objective_value(p, "mota") == 75.0
    assert set(OBJECTIVES) >= {"hota+idf1", "mota+idf1"}
    with pytest.raises(UtrackError, match="objective must be one of"):
        objective_value(p, "hota+mota")


def test_leave_one_out_never_uses_the_held_out_sequence():
    # "b" is better on a, b, c; "c" only on d, by a lot. Without d, "b" wins (so d gets
    # "b", although "c" is best on d); without any of a, b, c, "c" wins on the other three.
    scores = {
        "default": {n: sc(hota=50.0) for n in "abcd"},
        "b": {**{n: sc(hota=55.0) for n in "abc"}, "d": sc(hota=40.0)},
        "c": {**{n: sc(hota=45.0) for n in "abc"}, "d": sc(hota=90.0)},
    }
    cv = cross_validate(scores, objective="hota")
    assert cv.fold_choices == {"a": "c", "b": "c", "c": "c", "d": "b"}
    # all four sequences: b (mean 51.25) < c (56.25): the final choice uses them all
    assert cv.chosen == "c"
    # held-out scores: c on a, b, c (45 each), b on d (40): tuning loses to the default here
    assert cv.tuned["HOTA"] == pytest.approx((45 * 3 + 40) / 4)
    assert cv.default["HOTA"] == pytest.approx(50.0)
    # ... so the selection does not pay under cross-validation: the default is recommended
    assert not cv.tuning_pays and cv.recommended == "default" == cv.default_label
    assert cv.to_dict()["recommended"] == "default"
    # four folds of four sequences is leave-one-out
    assert cross_validate(scores, objective="hota", folds=4).fold_choices == cv.fold_choices


def test_a_candidate_better_everywhere_is_recommended():
    scores = {"default": {n: sc(hota=50.0) for n in "abc"},
              "good": {n: sc(hota=52.0) for n in "abc"},
              "bad": {n: sc(hota=40.0) for n in "abc"}}
    cv = cross_validate(scores, objective="hota")
    assert set(cv.fold_choices.values()) == {"good"}
    assert cv.tuned["HOTA"] == pytest.approx(52.0)
    assert cv.tuning_pays and cv.recommended == cv.chosen == "good"


def test_ties_keep_the_default_and_kfold_groups():
    scores = {"default": {n: sc() for n in "abcd"}, "other": {n: sc() for n in "abcd"}}
    cv = cross_validate(scores, folds=2)
    assert cv.chosen == "default" and set(cv.fold_choices.values()) == {"default"}
    assert not cv.tuning_pays and cv.recommended == "default"  # a tie does not pay
    with pytest.raises(UtrackError, match="folds must be an integer in"):
        cross_validate(scores, folds=5)
    with pytest.raises(UtrackError, match="at least two labelled sequences"):
        cross_validate({"default": {"a": sc()}})
    with pytest.raises(UtrackError, match="covers other sequences"):
        cross_validate({"default": {"a": sc(), "b": sc()}, "x": {"a": sc(), "c": sc()}})


def test_calibrated_candidates_start_with_the_preset_and_are_distinct():
    for tracker in ("bytetrack", "ocsort"):
        cands = calibrated_candidates(tracker)  # type: ignore[arg-type]
        assert cands[0].label == "default"
        assert cands[0].config == uncertaintytrack(tracker, variant="calibrated")  # type: ignore[call-overload]
        configs = [c.config for c in cands]
        assert len({repr(c) for c in configs}) == len(configs)
        assert len({c.label for c in cands}) == len(cands)
    assert len(calibrated_candidates("ocsort")) == 12  # 2 noise modes x 6 gates

"""Result objects: JSON shape, the table formatter, relative change."""

from __future__ import annotations

import dataclasses
import json

import pytest

from utrack_core.errors import UtrackError
from utrack_core.eval import (
    DEFAULT_COLUMNS,
    ClassResult,
    EvaluationResult,
    TrackingScores,
    format_table,
    relative_change,
)

ZERO = TrackingScores(**dict.fromkeys((f.name for f in dataclasses.fields(TrackingScores)), 0))


def _scores(**kw: float) -> TrackingScores:
    return dataclasses.replace(ZERO, **kw)


def _single() -> EvaluationResult:
    seqs = {"A": _scores(HOTA=50.0, FP=3, IDs=2), "B": _scores(HOTA=70.125, FP=4, IDs=1)}
    comb = _scores(HOTA=61.0, FP=7, IDs=3)
    return EvaluationResult(
        benchmark="MOT17",
        classes=("pedestrian",),
        combined=comb,
        sequences=seqs,
        per_class={"pedestrian": ClassResult(combined=comb, sequences=seqs)},
        averaged_classes=("pedestrian",),
    )


def _multi() -> EvaluationResult:
    car = ClassResult(
        combined=_scores(HOTA=60.0, MOTA=50.0, IDF1=70.0), sequences={"v": _scores(HOTA=60.0)}
    )
    ped = ClassResult(
        combined=_scores(HOTA=40.0, MOTA=30.0, IDF1=50.0), sequences={"v": _scores(HOTA=40.0)}
    )
    return EvaluationResult(
        benchmark="BDD100K",
        classes=("car", "pedestrian"),
        combined=_scores(HOTA=50.0, MOTA=40.0, IDF1=60.0),
        sequences={"v": _scores(HOTA=50.0)},
        per_class={"car": car, "pedestrian": ped},
        averaged_classes=("car", "pedestrian"),
        detection_averaged=_scores(HOTA=55.0),
    )


def test_plain_table() -> None:
    text = format_table(_single(), columns=["HOTA", "FP", "IDs"])
    assert text.splitlines() == [
        "sequence   HOTA  FP  IDs",
        "A         50.00   3    2",
        "B         70.12   4    1",  # 70.125 -> 70.12 (round half to even of the binary value)
        "COMBINED  61.00   7    3",
    ]


def test_markdown_table_and_method() -> None:
    r = _single()
    text = r.format_table(markdown=True, precision=1)
    lines = text.splitlines()
    assert lines[0] == "| sequence | " + " | ".join(DEFAULT_COLUMNS) + " |"
    assert lines[1].startswith("| --- |")
    assert lines[-1].startswith("| COMBINED | 61.0 |")


def test_multiclass_table_rows() -> None:
    labels = [line.split()[0] for line in format_table(_multi()).splitlines()]
    assert labels == ["class", "car", "pedestrian", "CLASS", "ALL"]
    assert "CLASS MEAN" in format_table(_multi())
    assert "ALL DETECTIONS" in format_table(_multi())


def test_to_dict_shapes() -> None:
    single = json.loads(json.dumps(_single().to_dict()))
    assert set(single) == {
        "benchmark",
        "classes",
        "averaged_classes",
        "combined",
        "sequences",
        "per_class",
    }
    assert single["sequences"]["B"]["HOTA"] == 70.125
    multi = _multi().to_dict()
    assert multi["m_metrics"] == {"mHOTA": 50.0, "mMOTA": 40.0, "mIDF1": 60.0}
    assert multi["detection_averaged"]["HOTA"] == 55.0
    assert multi["per_class"]["car"]["sequences"]["v"]["HOTA"] == 60.0


def test_result_mappings_are_read_only() -> None:
    r = _single()
    with pytest.raises(TypeError):
        r.sequences["C"] = ZERO  # type: ignore[index]


def test_relative_change() -> None:
    base = _single()
    new = dataclasses.replace(base, combined=_scores(IDs=2, HOTA=61.0))
    assert relative_change(new, base) == pytest.approx(100 * (2 - 3) / 3)
    assert relative_change(new, base, metric="HOTA") == 0.0
    with pytest.raises(UtrackError, match="baseline's FN is 0"):
        relative_change(new, base, metric="FN")
    with pytest.raises(UtrackError, match="unknown"):
        relative_change(new, base, metric="IDSW")


def test_table_errors() -> None:
    with pytest.raises(UtrackError, match=r"unknown \['MOTAL'\]"):
        format_table(_single(), columns=["MOTAL"])
    with pytest.raises(UtrackError, match="at least one"):
        format_table(_single(), columns=[])
    with pytest.raises(UtrackError, match="precision must be"):
        format_table(_single(), precision=-1)

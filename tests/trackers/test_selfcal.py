"""ByteTrack with covariance_scale="online"/"online_measurement"/"guarded" (issue #29 part 2)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from utrack_core.calibration.model import load_model
from utrack_core.config import OCSORTConfig, UncertaintyConfig
from utrack_core.detections import Detections
from utrack_core.errors import UtrackError
from utrack_core.io import read_detections
from utrack_core.io.runner import build_tracker
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT

SAMPLE = Path(__file__).resolve().parents[2] / "src/utrack_core/data/sample/MOT17-09-FRCNN"


@pytest.fixture(scope="module")
def frames() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The bundled sample's first 150 frames: boxes, scores, the bundled model's covariances."""
    model = load_model(SAMPLE / "covariance_model.json")
    return [(d.boxes, d.scores, model.predict(d.boxes, d.scores, (1920.0, 1080.0)))
            for _, d in read_detections(SAMPLE / "det.txt", frames=range(1, 151))]


def _run(mode: str, frames: Any, k: float = 1.0, covs: bool = True) -> tuple[Any, list[Any]]:
    cfg = uncertaintytrack("bytetrack", variant="calibrated")
    cfg = dataclasses.replace(
        cfg, uncertainty=dataclasses.replace(cfg.uncertainty, covariance_scale=mode))  # type: ignore[arg-type]
    tracker = build_tracker(cfg)
    out = []
    for b, s, c in frames:
        t = tracker.update(Detections(boxes=b, scores=s, covariances=c * k if covs else None))
        out.append((t.ids.tolist(), t.boxes.round(6).tolist()))
    return tracker, out


def test_fixed_keeps_scale_one(frames: Any) -> None:
    tracker, _ = _run("fixed", frames)
    assert tracker.covariance_scale == 1.0


def test_measurement_statistic_undoes_a_misscaled_model(frames: Any) -> None:
    """R times 10 ends with a scale about a tenth: the filter sees the same noise."""
    a, out_a = _run("online_measurement", frames)
    b, out_b = _run("online_measurement", frames, k=10.0)
    assert a.covariance_scale < 1.0  # MOT17 errors persist: innovations are smaller than R
    assert 9.0 < a.covariance_scale / b.covariance_scale < 11.0  # (measured: 9.95)
    fixed_a, fixed_b = _run("fixed", frames)[1], _run("fixed", frames, k=10.0)[1]
    # online the two models give nearly the same boxes, fixed not (measured: 0.017 px
    # against 1.67; the estimate's warm start corrects the scale from the first matches)
    assert _box_gap(out_a, out_b) < 0.1 * _box_gap(fixed_a, fixed_b)


def _box_gap(a: list[Any], b: list[Any]) -> float:
    """Mean |box difference| (px) of two runs whose ids agree in every frame."""
    assert [x[0] for x in a] == [y[0] for y in b]
    return float(np.mean([np.abs(np.subtract(x[1], y[1])).mean()
                          for x, y in zip(a, b, strict=True) if x[1]]))


def test_innovation_statistic_moves_against_the_error(frames: Any) -> None:
    """Larger covariances, smaller scale; but ByteTrack's process noise alone already
    explains most innovations, so even a 100-fold too small R is scaled *down*
    (docs/calibration.md): the textbook NIS cannot identify R's scale here."""
    small = _run("online", frames, k=0.01)[0].covariance_scale
    large = _run("online", frames, k=100.0)[0].covariance_scale
    assert large < small < 1.0


def test_online_without_covariances_is_the_fixed_tracker(frames: Any) -> None:
    tracker, out = _run("online", frames, covs=False)
    assert out == _run("fixed", frames, covs=False)[1]
    assert tracker.covariance_scale == 1.0 and tracker._selfcal is not None
    assert tracker._selfcal.matches == 0


def test_reset_forgets_the_scale(frames: Any) -> None:
    tracker, _ = _run("online", frames)
    assert tracker.covariance_scale != 1.0
    tracker.reset()
    assert tracker.covariance_scale == 1.0


def test_guard_leaves_an_over_confident_model_as_given(frames: Any) -> None:
    """R a 16th of the model's: the estimate rises above 1, so the guard applies R as
    given and the tracker is the fixed one, bit for bit."""
    tracker, out = _run("guarded", frames, k=1 / 16)
    assert tracker._selfcal is not None and tracker._selfcal.estimate > 1.0
    assert tracker.covariance_scale == 1.0
    assert out == _run("fixed", frames, k=1 / 16)[1]


def test_guard_shrinks_an_under_confident_model(frames: Any) -> None:
    """R 16 times the model's: the guard shrinks it (on the sample the estimate reads 0.012,
    so R ends about 0.77 times the model's), and the boxes move back to those of the model
    as given (measured: 0.14 px from them against 2.04 px unguarded)."""
    tracker, out = _run("guarded", frames, k=16.0)
    est = tracker._selfcal.estimate  # type: ignore[union-attr]
    assert tracker.covariance_scale == pytest.approx(est / 0.25) and 0.1 < 16 * est / 0.25 < 10
    given = _run("fixed", frames)[1]
    fixed16 = _run("fixed", frames, k=16.0)[1]
    assert _box_gap_any(out, given) < 0.2 * _box_gap_any(fixed16, given)


def _box_gap_any(a: list[Any], b: list[Any]) -> float:
    """Mean |box difference| (px) over the ids two runs output in the same frame."""
    gaps = []
    for (ia, ba), (ib, bb) in zip(a, b, strict=True):
        where = {i: k for k, i in enumerate(ib)}
        gaps += [np.abs(np.subtract(ba[k], bb[where[i]])).mean()
                 for k, i in enumerate(ia) if i in where]
    return float(np.mean(gaps))


@pytest.mark.parametrize("mode", ["online", "online_measurement", "guarded"])
def test_ocsort_refuses_online_scale(mode: str) -> None:
    cfg = OCSORTConfig(uncertainty=UncertaintyConfig(measurement_noise="jacobian",
                                                     covariance_scale=mode))  # type: ignore[arg-type]
    with pytest.raises(UtrackError) as err:
        OCSORT(cfg)
    assert str(err.value) == (
        f"uncertainty.covariance_scale={mode!r} applies to ByteTrack only (OC-SORT's "
        "calibrated filter uses SORT's fixed R); set it to 'fixed'"
    )


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(UtrackError) as err:
        UncertaintyConfig(covariance_scale="auto")  # type: ignore[arg-type]
    assert str(err.value) == (
        "covariance_scale must be 'fixed', 'online', 'online_measurement' or 'guarded', "
        "got 'auto'"
    )


def test_the_calibrated_preset_is_the_guarded_tracker(frames: Any) -> None:
    """Since session 19 the calibrated ByteTrack preset guards its scale: on a model 16
    times too cautious it gives the guarded tracks, not those of R as given."""
    tracker = build_tracker(uncertaintytrack("bytetrack", variant="calibrated"))
    out = []
    for b, s, c in frames:
        t = tracker.update(Detections(boxes=b, scores=s, covariances=c * 16.0))
        out.append((t.ids.tolist(), t.boxes.round(6).tolist()))
    assert tracker.covariance_scale < 0.5
    assert out == _run("guarded", frames, k=16.0)[1]
    assert out != _run("fixed", frames, k=16.0)[1]

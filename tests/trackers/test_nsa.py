"""The score-only control: StrongSORT's NSA Kalman filter, ``measurement_noise="nsa"`` (#29).

StrongSORT (Du et al., IEEE TMM 2023, eq. 5; its released ``KalmanFilter.project``) scales
every standard deviation of the base tracker's R by ``1 - score``. The references are the
textbook filter and filterpy of test_independent_references.py with R times
``(1 - score)^2``; a covariance-free detection stream suffices (NSA needs no covariances).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.io.runner import build_tracker, tracker_config

from .test_independent_references import (
    MISSED,
    N_FRAMES,
    _bytetrack_reference,
    _one_object,
    jac_sr_to_xyxy,
    map_cov,
    ocsort_filterpy,
    sr_of,
)

SCORE = 0.8  # above both trackers' high thresholds: every frame is a first-round match


def _nsa(name: str) -> object:
    cfg = tracker_config(name)
    unc = dataclasses.replace(cfg.uncertainty, measurement_noise="nsa")  # type: ignore[attr-defined]
    return build_tracker(dataclasses.replace(cfg, uncertainty=unc))  # type: ignore[type-var]


def _dets(box: np.ndarray, score: float = SCORE) -> Detections:
    return Detections(boxes=box[None], scores=[score], labels=[0])


def test_bytetrack_nsa_follows_the_textbook_filter_with_scaled_r() -> None:
    tracker = _nsa("bytetrack")
    boxes, _ = _one_object()
    expected = _bytetrack_reference("fixed", r_scale=(1.0 - SCORE) ** 2)
    for f in range(N_FRAMES):
        tracks = tracker.update(Detections.empty() if f == MISSED else _dets(boxes[f]))
        if expected[f] is None:
            assert len(tracks) == 0
            continue
        box, cov = expected[f]
        np.testing.assert_allclose(tracks.boxes[0], box, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(tracks.covariances[0], cov, rtol=1e-8, atol=1e-10)


def test_ocsort_nsa_follows_filterpy_with_scaled_r() -> None:
    tracker = _nsa("ocsort")
    boxes, _ = _one_object()
    kf = ocsort_filterpy(boxes[0])
    for f in range(N_FRAMES):
        if f:
            if kf.x[6, 0] + kf.x[2, 0] <= 0:
                kf.x[6, 0] = 0.0
            kf.predict()
            kf.update(sr_of(boxes[f])[:, None], R=kf.R * (1.0 - SCORE) ** 2)
        tracks = tracker.update(_dets(boxes[f]))
        assert tracks.ids.tolist() == [1], f
        expected = map_cov(jac_sr_to_xyxy(kf.x[:, 0]), kf.P)
        np.testing.assert_allclose(tracks.covariances[0], expected, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
def test_nsa_trusts_confident_detections_more(name: str) -> None:
    # the more confident the detections, the smaller the posterior covariance
    boxes, _ = _one_object()
    spread = {}
    for score in (0.7, 0.95):
        tracker = _nsa(name)
        for f in range(6):
            tracks = tracker.update(_dets(boxes[f], score))
        spread[score] = float(np.trace(tracks.covariances[0]))
    assert spread[0.95] < 0.5 * spread[0.7]


def test_nsa_is_a_valid_mode_and_named_in_the_error() -> None:
    assert UncertaintyConfig(measurement_noise="nsa").measurement_noise == "nsa"
    with pytest.raises(UtrackError, match="'scaled' or 'nsa'"):
        UncertaintyConfig(measurement_noise="nope")  # type: ignore[arg-type]

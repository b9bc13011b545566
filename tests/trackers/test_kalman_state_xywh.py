"""ByteTrack with BoT-SORT's ``[cx, cy, w, h]`` Kalman state (``kalman_state="xywh"``).

The reference is a textbook Kalman filter written here for one track (dense F, Q, R, P0 of
BoT-SORT's ``tracker/kalman_filter.py``; its ``multi_gmc`` warp ``kron(I_4, M)``), and the
output covariance ``J P J^T`` with the xywh -> xyxy Jacobian written out.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from utrack_core.camera_motion import warp_xywh_state
from utrack_core.config import ByteTrackConfig, UncertaintyConfig
from utrack_core.detections import Detections
from utrack_core.errors import UtrackError
from utrack_core.io import read_mot_results
from utrack_core.io.config_toml import config_from_toml, config_to_toml
from utrack_core.trackers import ByteTrack

from ..cli.test_conventions import one_error_line, run

SINGLE_BACKEND = True  # the xywh state runs on the NumPy kernels only
WP, WV = 1.0 / 20, 1.0 / 160
F = np.eye(8) + np.eye(8, k=4)
H = np.eye(4, 8)
#: d(x1, y1, x2, y2) / d(cx, cy, w, h)
J_OUT = np.array([[1, 0, -0.5, 0], [0, 1, 0, -0.5], [1, 0, 0.5, 0], [0, 1, 0, 0.5]], float)
#: d(cx, cy, w, h) / d(x1, y1, x2, y2)
J_IN = np.array([[0.5, 0, 0.5, 0], [0, 0.5, 0, 0.5], [-1, 0, 1, 0], [0, -1, 0, 1]], float)


def _xywh(b: np.ndarray) -> np.ndarray:
    return np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2, b[2] - b[0], b[3] - b[1]])


class _TextbookKF:
    """One track's filter, step by step, from the formulas (no code shared with src/)."""

    def __init__(self, box: np.ndarray, R0: np.ndarray | None) -> None:
        z = _xywh(box)
        self.x = np.r_[z, np.zeros(4)]
        w, h = z[2], z[3]
        self.P = np.diag(np.square([2 * WP * w, 2 * WP * h, 2 * WP * w, 2 * WP * h,
                                    10 * WV * w, 10 * WV * h, 10 * WV * w, 10 * WV * h]))
        if R0 is not None:
            self.P[:4, :4] = R0

    def warp(self, A: np.ndarray) -> None:
        K = np.kron(np.eye(4), A[:, :2])
        self.x = K @ self.x
        self.x[:2] += A[:, 2]
        self.P = K @ self.P @ K.T

    def predict(self, lost: bool = False) -> None:
        if lost:
            self.x[6] = self.x[7] = 0.0
        w, h = self.x[2], self.x[3]
        Q = np.diag(np.square([WP * w, WP * h, WP * w, WP * h, WV * w, WV * h, WV * w, WV * h]))
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def fixed_R(self) -> np.ndarray:
        w, h = self.x[2], self.x[3]
        return np.diag(np.square([WP * w, WP * h, WP * w, WP * h]))

    def update(self, box: np.ndarray, R: np.ndarray) -> None:
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (_xywh(box) - H @ self.x)
        self.P = (np.eye(8) - K @ H) @ self.P

    def output(self) -> tuple[np.ndarray, np.ndarray]:
        cx, cy, w, h = self.x[:4]
        return (np.array([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]),
                J_OUT @ self.P[:4, :4] @ J_OUT.T)


def _boxes(n: int) -> np.ndarray:
    """A person walking right and growing, width and height changing at different rates."""
    t = np.arange(n, dtype=float)[:, None]
    x1, y1 = 100 + 3.0 * t, 50 + 0.5 * t
    w, h = 40 + 0.8 * t + 0.6 * np.sin(t), 100 + 1.5 * t
    return np.hstack([x1, y1, x1 + w, y1 + h])


def _det_cov(i: int) -> np.ndarray:
    """A full, frame-dependent detector covariance over (x1, y1, x2, y2)."""
    L = np.array([[2.0, 0, 0, 0], [0.3, 3.0, 0, 0], [0.1, -0.2, 1.5, 0], [0.0, 0.4, 0.2, 2.5]])
    C = L @ L.T * (1 + 0.1 * i)
    return C


def _config(mode: str = "fixed") -> ByteTrackConfig:
    return ByteTrackConfig(kalman_state="xywh", backend="numpy", solver="numpy",
                           uncertainty=UncertaintyConfig(measurement_noise=mode))


WARP = np.array([[1.01, 0.02, 3.0], [-0.015, 0.99, -2.0]])


@pytest.mark.parametrize("mode", ["fixed", "nsa", "jacobian"])
@pytest.mark.parametrize("cmc", [False, True])
def test_one_track_matches_the_textbook_filter(mode: str, cmc: bool) -> None:
    boxes = _boxes(12)
    score = 0.9
    missed = {6}  # a frame without detections: the track is lost, then re-found
    tracker = ByteTrack(_config(mode))
    ref: _TextbookKF | None = None
    lost = False
    checked = 0
    for i, box in enumerate(boxes):
        A = WARP if cmc and i > 0 else None
        cov = _det_cov(i)
        if i in missed:
            out = tracker.update(Detections.empty(), camera_motion=A)
            assert ref is not None
            if A is not None:
                ref.warp(A)
            ref.predict(lost)
            lost = True
            assert len(out) == 0
            continue
        dets = Detections(boxes=box[None], scores=[score],
                          covariances=cov[None] if mode == "jacobian" else None)
        out = tracker.update(dets, camera_motion=A)
        R_det = J_IN @ cov @ J_IN.T
        if ref is None:
            ref = _TextbookKF(box, R_det if mode == "jacobian" else None)
        else:
            if A is not None:
                ref.warp(A)
            ref.predict(lost)
            R = {"fixed": ref.fixed_R(), "nsa": ref.fixed_R() * (1 - score) ** 2,
                 "jacobian": R_det}[mode]
            ref.update(box, R)
        lost = False
        box_ref, cov_ref = ref.output()
        assert out.ids.tolist() == [1]
        np.testing.assert_allclose(out.boxes[0], box_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.covariances[0], cov_ref, rtol=1e-6, atol=1e-9)
        checked += 1
    assert checked == len(boxes) - len(missed)


def test_xywh_differs_from_xyah_and_default_is_xyah() -> None:
    """The option changes the numbers (a test that can fail), and is off by default."""
    assert ByteTrackConfig().kalman_state == "xyah"
    boxes = _boxes(5)
    outs = {}
    for state in ("xyah", "xywh"):
        t = ByteTrack(dataclasses.replace(_config(), kalman_state=state))
        for b in boxes:
            out = t.update(Detections(boxes=b[None], scores=[0.9]))
        outs[state] = out
    assert not np.allclose(outs["xyah"].covariances, outs["xywh"].covariances)
    # xyah: x and y variances of a box both scale with h; xywh: x with w, y with h.
    c = outs["xywh"].covariances[0]
    w, h = boxes[-1, 2] - boxes[-1, 0], boxes[-1, 3] - boxes[-1, 1]
    assert c[0, 0] / c[1, 1] == pytest.approx((w / h) ** 2, rel=0.05)


def test_scaled_noise_runs_on_the_xywh_state() -> None:
    t = ByteTrack(_config("scaled"))
    for i, b in enumerate(_boxes(6)):
        out = t.update(Detections(boxes=b[None], scores=[0.9], covariances=_det_cov(i)[None]))
    assert out.ids.tolist() == [1]
    assert np.all(np.linalg.eigvalsh(out.covariances[0]) > 0)


def test_warp_xywh_state_is_botsort_multi_gmc() -> None:
    rng = np.random.default_rng(7)
    mean = rng.normal(size=(3, 8)) * 10
    L = rng.normal(size=(3, 8, 8))
    cov = L @ L.swapaxes(1, 2)
    m, c = warp_xywh_state(mean, cov, WARP)
    K = np.kron(np.eye(4), WARP[:, :2])
    expect = mean @ K.T
    expect[:, :2] += WARP[:, 2]
    np.testing.assert_allclose(m, expect, rtol=1e-12)
    assert c is not None
    np.testing.assert_allclose(c, K @ cov @ K.T, rtol=1e-10, atol=1e-10)


def test_kalman_state_round_trips_through_toml() -> None:
    cfg = _config("jacobian")
    back = config_from_toml(config_to_toml(cfg, tracker="bytetrack"))
    assert back == cfg and back.kalman_state == "xywh"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kalman_state": "xyxy"}, "kalman_state must be 'xyah' or 'xywh', got 'xyxy'"),
        ({"kalman_state": "xywh", "backend": "numba"},
         "kalman_state='xywh' runs on backend='numpy' only"),
        ({"kalman_state": "xywh",
          "uncertainty": UncertaintyConfig(measurement_noise="released")},
         "kalman_state='xywh' has no 'released' measurement noise"),
        ({"kalman_state": "xywh",
          "uncertainty": UncertaintyConfig(measurement_noise="jacobian",
                                           covariance_scale="online")},
         "kalman_state='xywh' needs covariance_scale='fixed', got 'online'"),
    ],
)
def test_unsupported_combinations_are_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(UtrackError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ByteTrackConfig(**kwargs)  # type: ignore[arg-type]


def test_numba_chosen_by_the_environment_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("numba", reason="numba is optional; UTRACK_BACKEND=numba needs it")
    monkeypatch.setenv("UTRACK_BACKEND", "numba")
    cfg = ByteTrackConfig(kalman_state="xywh")
    with pytest.raises(UtrackError, match="kalman_state='xywh' runs on the NumPy kernels only"):
        ByteTrack(cfg)


def test_cli_sets_the_state_and_refuses_numba_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = tmp_path / "det.txt"  # one person, width and height jittering apart
    dets.write_text("".join(f"{f},-1,{100 + 2 * f},50,{40 + 4 * np.sin(f):.2f},"
                            f"{100 + 5 * np.cos(f):.2f},0.9\n" for f in range(1, 21)))
    common = ["track", "--tracker", "ut-bytetrack", "--detections", dets, "--quiet"]
    outs = {}
    for state in ("xyah", "xywh"):
        outs[state] = tmp_path / f"{state}.txt"
        code, _, err = run(capsys, *common, "--output", outs[state], "--set",
                           f"kalman_state={state}")
        assert code == 0, err
    xyah, xywh = (read_mot_results(outs[s]) for s in ("xyah", "xywh"))
    assert len(xyah) == len(xywh) > 0  # same tracks, boxes from another filter
    assert outs["xyah"].read_bytes() != outs["xywh"].read_bytes()
    bad = tmp_path / "bad.txt"
    code, _, err = run(capsys, *common, "--output", bad, "--set", "kalman_state=xywh",
                       "--set", "backend=numba")
    line = one_error_line(err, "track")
    assert code == 2 and "kalman_state='xywh' runs on backend='numpy' only" in line
    assert "set backend='numpy'" in line and not bad.exists()

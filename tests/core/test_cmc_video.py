"""Issue #27: ``estimate_camera_motion`` on clips with a known camera warp.

Two kinds of clip: a noise texture shifted and zoomed by known amounts (no shared data, so
CI always runs it), and moving-camera clips cut from the PETS09 video (people walking
through a still scene) by panning and zooming a crop window with known affines.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.viz.camera_motion import SparseFlowEstimator, estimate_camera_motion

from ..conftest import shared_path

cv2 = pytest.importorskip("cv2", reason="estimating camera motion needs OpenCV (draw extra)")

OUT_W, OUT_H = 480, 360


def _window(t: int, pan: tuple[float, float], zoom: float) -> np.ndarray:
    """Source pixels to frame-t pixels: a crop window that pans and zooms with time."""
    s = (1.0 + zoom) ** t
    return np.array([[s, 0.0, -(60.0 + pan[0] * t) * s], [0.0, s, -(40.0 + pan[1] * t) * s]])


def _between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The camera warp from the frame of window `a` to that of window `b`: b a^-1."""
    inv = cv2.invertAffineTransform(a)
    return np.vstack([b, [0, 0, 1]])[:2] @ np.vstack([inv, [0, 0, 1]])


def _centre_error(est: np.ndarray, true: np.ndarray) -> float:
    c = np.array([OUT_W / 2, OUT_H / 2])
    return float(np.linalg.norm(est[:, :2] @ c + est[:, 2] - (true[:, :2] @ c + true[:, 2])))


def _clip(sources: list[np.ndarray], pan: tuple[float, float], zoom: float
          ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    windows = [_window(t, pan, zoom) for t in range(len(sources))]
    frames = [cv2.warpAffine(img, w, (OUT_W, OUT_H), flags=cv2.INTER_LINEAR)
              for img, w in zip(sources, windows, strict=True)]
    truth = [np.eye(2, 3)] + [_between(windows[t - 1], windows[t])
                              for t in range(1, len(windows))]
    return frames, truth


def _texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = (rng.random((576, 768)) * 255).astype(np.uint8)
    return cv2.GaussianBlur(noise, (5, 5), 1.5)  # corners a few pixels wide, as in video


@pytest.mark.parametrize(
    ("pan", "zoom"), [((3.0, 1.0), 0.0), ((-2.5, 1.5), 0.01), ((0.0, 0.0), -0.01)]
)
def test_noise_texture_warps_within_half_a_pixel_at_the_centre(
    pan: tuple[float, float], zoom: float
) -> None:
    frames, truth = _clip([_texture()] * 6, pan, zoom)
    result = estimate_camera_motion(frames)
    assert result.warps.shape == (6, 2, 3)
    assert np.array_equal(result.warps[0], np.eye(2, 3)) and result.inliers[0] == 0
    errors = [_centre_error(result.warps[t], truth[t]) for t in range(1, 6)]
    assert max(errors) < 0.05, errors  # measured: 0.003 to 0.013 px
    assert (result.inliers[1:] > 100).all()
    assert (result.rms[1:] < 0.5).all() and np.isnan(result.rms[0])
    # a pan shifts the scene the other way: the warp's translation is minus the pan
    if zoom == 0.0:
        assert np.allclose(result.warps[1:, :, 2], -np.array(pan), atol=0.2)


def _pets_frames(n: int) -> list[np.ndarray]:
    video = shared_path("data", "opencv-samples", "vtest.avi")
    cap = cv2.VideoCapture(str(video))
    frames = []
    for _ in range(n):
        ok, bgr = cap.read()
        assert ok
        frames.append(np.ascontiguousarray(bgr[:, :, ::-1]))
    cap.release()
    return frames


@pytest.mark.parametrize(("pan", "zoom"), [((4.0, 1.5), 0.0), ((-3.0, 2.0), 0.008)])
def test_pets09_moving_camera_clip_within_half_a_pixel_at_the_centre(
    pan: tuple[float, float], zoom: float
) -> None:
    frames, truth = _clip(_pets_frames(16), pan, zoom)
    result = estimate_camera_motion(frames)
    errors = [_centre_error(result.warps[t], truth[t]) for t in range(1, 16)]
    assert max(errors) < 0.5, errors
    assert (result.inliers[1:] >= 100).all(), result.inliers


def test_boxes_are_left_out_of_the_fit() -> None:
    # the left half moves with the "camera", the right half is one large object moving
    # the other way: without its box the fit may follow either; with it, the camera's
    texture = _texture(1)
    frames = []
    for t in range(4):
        f = np.roll(texture, 3 * t, axis=1).copy()
        f[:, 400:] = np.roll(texture, -5 * t, axis=1)[:, 400:]
        frames.append(f[:, :700])
    boxes = [np.array([[390.0, 0.0, 700.0, 576.0]])] * 4
    result = estimate_camera_motion(frames, boxes)
    assert np.allclose(result.warps[1:, 0, 2], 3.0, atol=0.2), result.warps[:, :, 2]


def test_too_few_corners_give_the_identity() -> None:
    flat = np.full((120, 160), 128, dtype=np.uint8)
    result = estimate_camera_motion([flat, flat, flat])
    assert np.array_equal(result.warps, np.tile(np.eye(2, 3), (3, 1, 1)))
    assert result.inliers.tolist() == [0, 0, 0] and np.isnan(result.rms).all()


def test_estimator_resumes_from_the_previous_frame_alone() -> None:
    frames, _ = _clip([_texture()] * 5, (2.0, 1.0), 0.005)
    whole = estimate_camera_motion(frames)
    est = SparseFlowEstimator()
    est.step(frames[2])  # primed with frame 2 only, as a resumed run of the CLI is
    A3, rms3, n3 = est.step(frames[3])
    assert np.array_equal(A3, whole.warps[3]) and rms3 == whole.rms[3] and n3 == whole.inliers[3]


def test_mistakes_raise_one_line_errors() -> None:
    frame = np.zeros((60, 80), dtype=np.uint8)
    with pytest.raises(UtrackError, match="boxes has 1 entries for a clip of more frames"):
        estimate_camera_motion([frame, frame], [None])
    with pytest.raises(UtrackError, match="more entries than the clip's 1 frames"):
        estimate_camera_motion([frame], [None, None])
    with pytest.raises(UtrackError, match=r"\(H, W, 3\) RGB or \(H, W\) grey uint8"):
        estimate_camera_motion([frame.astype(np.float64)])
    with pytest.raises(UtrackError, match="every frame of a clip must have one size"):
        estimate_camera_motion([frame, np.zeros((60, 90), dtype=np.uint8)])
    with pytest.raises(UtrackError, match="downscale must be >= 1"):
        SparseFlowEstimator(downscale=0.5)


def test_pets09_detection_boxes_make_the_estimate_tighter() -> None:
    # SORT's Faster R-CNN boxes of PETS09-S2L1 (this video), moved into the crop window:
    # the walking people are left out, the background alone gives the warp
    from utrack_core.camera_motion import warp_boxes
    from utrack_core.io import read_mot_detections

    det = shared_path("data", "MOT15", "detections", "sort_frcnn", "PETS09-S2L1", "det.txt")
    dets = dict(read_mot_detections(det, scores="rescale"))
    pan, zoom, n = (2.0, 1.0), 0.0, 40
    frames, truth = _clip(_pets_frames(n), pan, zoom)
    boxes = [warp_boxes(dets[t + 1].boxes, _window(t, pan, zoom)) if t + 1 in dets else None
             for t in range(n)]
    errors = {}
    for name, b in (("without", None), ("with", boxes)):
        result = estimate_camera_motion(frames, b)
        errors[name] = [_centre_error(result.warps[t], truth[t]) for t in range(1, n)]
    assert max(errors["with"]) < 0.5
    assert np.median(errors["with"]) < 0.5 * np.median(errors["without"]), errors


def test_docstring_example() -> None:
    rng = np.random.default_rng(0)
    texture = (rng.random((240, 330)) * 255).astype(np.uint8)
    clip = [texture[:, 0:320], texture[:, 4:324]]
    assert estimate_camera_motion(clip).warps[1][:, 2].round(1).tolist() == [-4.0, 0.0]

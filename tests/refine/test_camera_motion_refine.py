"""Issue #27: offline refinement that moves with the camera (``camera_motion=`` warps).

A synthetic scene: one person walks at constant velocity; the camera pans and zooms
irregularly, so in the image the person's path is not a straight line. The camera-aware
steps bridge a gap on the true (warped) boxes, the plain ones do not; identity warps give
the refinement without camera motion bit for bit; bad warps give one-line errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.camera_motion import warp_boxes
from utrack_core.errors import UtrackError
from utrack_core.refine import (
    RefineConfig,
    TrackResults,
    interpolate_tracks,
    refine_tracks,
    smooth_tracks,
    stitch_cost,
    stitch_tracks,
)

N = 40
GAP = range(15, 25)  # frames the tracker missed


def camera(n: int = N) -> np.ndarray:
    """Warps (n, 2, 3): line f - 1 enters MOT frame f; an irregular pan with a slight zoom."""
    w = [np.eye(2, 3)]
    for f in range(2, n + 1):
        z = 1.0 + 0.01 * np.cos(f / 4)
        w.append(np.array([[z, 0.002, 8 * np.sin(f / 3)], [-0.002, z, 2.0]]))
    return np.stack(w)


def seen(world: np.ndarray, warps: np.ndarray) -> np.ndarray:
    """World boxes (n, 4) (frame 1's pixels) as the moving camera sees them in each frame."""
    out, box = [world[0]], None
    for f in range(2, len(world) + 1):
        box = world[f - 1 : f]
        for g in range(2, f + 1):  # frame 1 -> frame f, one warp at a time (the box model)
            box = warp_boxes(box, warps[g - 1])
        out.append(box[0])
    return np.array(out)


@pytest.fixture(scope="module")
def scene() -> tuple[TrackResults, np.ndarray, np.ndarray]:
    warps = camera()
    world = np.array([[100 + 2.0 * f, 50, 140 + 2.0 * f, 150] for f in range(1, N + 1)])
    truth = seen(world, warps)
    keep = np.array([f for f in range(1, N + 1) if f not in GAP])
    return TrackResults.from_arrays(keep, [1] * len(keep), truth[keep - 1]), truth, warps


def gap_error(out: TrackResults, truth: np.ndarray) -> float:
    rows = np.isin(out.frames, list(GAP))
    assert sorted(out.frames[rows].tolist()) == list(GAP)  # every missed frame is filled
    return float(np.abs(out.boxes[rows] - truth[out.frames[rows] - 1]).max())


def test_the_scene_needs_camera_motion(scene):
    _, truth, _ = scene
    # the image path bends: a straight line across the gap misses it by tens of pixels
    t = (np.array(GAP) - 14) / 11.0
    line = truth[13] + t[:, None] * (truth[25] - truth[13])
    assert np.abs(line - truth[np.array(GAP) - 1]).max() > 20


def test_interpolation_lands_on_the_warped_positions(scene):
    r, truth, warps = scene
    assert gap_error(interpolate_tracks(r), truth) > 20
    assert gap_error(interpolate_tracks(r, camera_motion=warps), truth) < 1e-9


def test_smoother_fills_the_gap_on_the_warped_positions(scene):
    r, truth, warps = scene
    assert gap_error(smooth_tracks(r), truth) > 20
    aware = smooth_tracks(r, camera_motion=warps)
    assert gap_error(aware, truth) < 0.5
    # and the observed rows stay where they were (constant velocity in the scene)
    obs = ~np.isin(aware.frames, list(GAP))
    assert np.abs(aware.boxes[obs] - truth[aware.frames[obs] - 1]).max() < 0.5


def test_translation_smoothing_equals_smoothing_the_stabilised_scene():
    # a pure translation keeps heights, so ByteTrack's noise is unchanged: smoothing the
    # image tracks with the warps == smoothing the still scene, then moving it by the camera
    rng = np.random.default_rng(0)
    n = 30
    warps = np.tile(np.eye(2, 3), (n, 1, 1))
    warps[1:, :, 2] = rng.normal(0, 6, size=(n - 1, 2))
    frames = np.array([f for f in range(1, n + 1) if f not in (9, 10, 11)])
    world = np.array([[50 + 3.0 * f, 80 + 0.5 * f, 90 + 3.0 * f, 200 + 0.5 * f] for f in frames])
    world += rng.normal(0, 1.5, size=world.shape)
    shift = np.cumsum(warps[:, :, 2], axis=0)  # frame 1's pixels -> frame f's
    image = world + np.tile(shift[frames - 1], 2)
    still = smooth_tracks(TrackResults.from_arrays(frames, [3] * len(frames), world))
    moving = smooth_tracks(TrackResults.from_arrays(frames, [3] * len(frames), image),
                           camera_motion=warps)
    assert moving.frames.tolist() == still.frames.tolist() == list(range(1, n + 1))
    np.testing.assert_allclose(moving.boxes, still.boxes + np.tile(shift[still.frames - 1], 2),
                               atol=1e-6)
    np.testing.assert_allclose(moving.covariances, still.covariances, atol=1e-9)


def test_stitch_links_across_a_camera_jump_only_when_camera_aware():
    # a still person; the camera pans 150 px during a 10-frame gap between two fragments
    n = 30
    warps = np.tile(np.eye(2, 3), (n, 1, 1))
    warps[11:21, 0, 2] = -15.0  # into frames 12-21
    shift = np.cumsum(warps[:, 0, 2])
    frames = np.array([*range(1, 11), *range(21, 31)])
    boxes = np.array([[300.0 + shift[f - 1], 100, 340 + shift[f - 1], 200] for f in frames])
    r = TrackResults.from_arrays(frames, [1] * 10 + [2] * 10, boxes)
    plain = stitch_cost(r)[1][0, 1]
    aware = stitch_cost(r, camera_motion=warps)[1][0, 1]
    gate = RefineConfig().stitch_gate
    assert plain > 3 * gate and aware < 0.01 * gate
    assert stitch_tracks(r).ids.tolist() == [1] * 10 + [2] * 10
    assert stitch_tracks(r, camera_motion=warps).ids.tolist() == [1] * 20


def several_tracks() -> TrackResults:
    """Three tracks with gaps and covariances (the tracker's output shape)."""
    rng = np.random.default_rng(3)
    rows = []
    for tid, (x0, vx, frames) in enumerate(
        [(10, 2.0, [*range(1, 12), *range(16, 31)]), (300, -1.5, range(3, 26)),
         (150, 0.5, [*range(1, 9), *range(20, 31)])], start=1
    ):
        for f in frames:
            x = x0 + vx * f + rng.normal(0, 1)
            rows.append((f, tid, [x, 40.0, x + 30, 120.0 + rng.normal(0, 1)]))
    rows.sort(key=lambda r: r[0])
    frames_, ids, boxes = zip(*rows, strict=True)
    covs = np.array([np.diag([4.0, 4, 4, 4]) + 0.5 for _ in rows])
    return TrackResults.from_arrays(frames_, ids, boxes, covariances=covs)


@pytest.mark.parametrize("steps", ["stitch", "interpolate", "smooth", "stitch,interpolate",
                                   "stitch,smooth"])
@pytest.mark.parametrize("identity", ["none", "identities"])
def test_identity_warps_give_the_plain_output_bit_for_bit(steps, identity):
    r = several_tracks()
    cam = None if identity == "none" else np.tile(np.eye(2, 3), (30, 1, 1))
    a = refine_tracks(r, steps=steps)
    b = refine_tracks(r, steps=steps, camera_motion=cam)
    for name in ("frames", "ids", "boxes", "scores", "origin", "covariances"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.boxes.tobytes() == b.boxes.tobytes()


@pytest.mark.parametrize(
    ("warps", "message"),
    [
        (np.eye(2, 3), r"^camera_motion must be per-frame warps of shape \(N, 2, 3\) \(warps\[f "
                       r"- 1\] enters MOT frame f\), got shape \(2, 3\)$"),
        (np.tile(np.eye(2, 3), (20, 1, 1)), r"^camera_motion has 20 warps \(MOT frames 1-20\) "
                                            r"but the tracks reach frame 30; give one warp per "
                                            r"frame of the sequence$"),
        (np.concatenate([np.tile(np.eye(2, 3), (7, 1, 1)), [[[np.nan, 0, 0], [0, 1, 0]]],
                         np.tile(np.eye(2, 3), (22, 1, 1))]),
         r"^camera_motion\[7\] \(into MOT frame 8\) contains NaN or inf"),
        (np.concatenate([np.tile(np.eye(2, 3), (9, 1, 1)), [[[1.0, 0, 0], [0, -1, 0]]],
                         np.tile(np.eye(2, 3), (20, 1, 1))]),
         r"^camera_motion\[9\] \(into MOT frame 10\) is not an orientation-keeping invertible"),
    ],
)
@pytest.mark.parametrize("step", ["stitch", "interpolate", "smooth"])
def test_bad_warps_give_one_line_errors(warps, message, step):
    with pytest.raises(UtrackError, match=message) as info:
        refine_tracks(several_tracks(), steps=step, camera_motion=warps)
    assert "\n" not in str(info.value)

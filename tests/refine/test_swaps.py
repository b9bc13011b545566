"""Swap repair (``resolve_swaps``): synthetic crossings, turn-arounds, no meetings; the CLI."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from utrack_core.io import read_mot_results
from utrack_core.refine import (
    CHI2_8DOF_95,
    RefineConfig,
    TrackResults,
    parse_steps,
    refine_tracks,
    resolve_swaps,
    swap_events,
)

from ..cli.test_conventions import one_error_line, run

FRAMES = list(range(1, 41))


def walk(x0: float, vx: float, h: float, y0: float = 0.0) -> list[list[float]]:
    """A box of height `h` (width 0.4 h) moving `vx` px/frame, over FRAMES."""
    return [[x0 + vx * f, y0, x0 + vx * f + 0.4 * h, y0 + h] for f in FRAMES]


def turn(x0: float, vx: float, h: float, y0: float, at: int) -> list[list[float]]:
    """As `walk`, turning back at frame `at`."""
    xs = [x0 + vx * f if f <= at else x0 + vx * (2 * at - f) for f in FRAMES]
    return [[x, y0, x + 0.4 * h, y0 + h] for x in xs]


def two(first: list[list[float]], second: list[list[float]]) -> TrackResults:
    return TrackResults.from_arrays(FRAMES * 2, [1] * 40 + [2] * 40, first + second)


# a tall person walking right and a shorter one walking left cross at frame ~20
TALL, SHORT = walk(0, 4, 100), walk(160, -4, 80, y0=10)


def test_a_swap_at_a_crossing_is_repaired():
    # the online tracker gave id 1 the short person from frame 21 on, and id 2 the tall one
    swapped = two(TALL[:20] + SHORT[20:], SHORT[:20] + TALL[20:])
    ids, events = swap_events(swapped)
    assert events.exchanged.tolist() == [True] and events.ids.tolist() == [[1, 2]]
    assert events.gain[0] > CHI2_8DOF_95
    out = resolve_swaps(swapped)
    tall = swapped.boxes[:, 3] - swapped.boxes[:, 1] == 100
    assert out.ids[tall].tolist() == [1] * 40 and out.ids[~tall].tolist() == [2] * 40
    np.testing.assert_array_equal(out.ids, ids)
    np.testing.assert_array_equal(out.boxes, swapped.boxes)  # ids only, rows in order
    np.testing.assert_array_equal(out.frames, swapped.frames)


def test_a_true_crossing_is_kept():
    r = two(TALL, SHORT)
    _, events = swap_events(r)
    assert events.exchanged.tolist() == [False] and events.gain[0] < -CHI2_8DOF_95
    assert resolve_swaps(r) is r


def test_two_people_who_turn_around_are_untouched():
    # they meet and both walk back: by velocity alone an exchange fits, by size it does not
    r = two(turn(0, 4, 100, 0, 20), turn(160, -4, 80, 10, 20))
    _, events = swap_events(r)
    assert len(events.gain) == 1 and not events.exchanged[0]
    assert 0 < events.gain[0] < CHI2_8DOF_95  # motion alone would exchange them
    assert resolve_swaps(r) is r


def test_tracks_that_never_overlap_are_identical():
    r = two(walk(0, 4, 100), walk(0, 4, 100, y0=300))
    _, events = swap_events(r)
    assert len(events.gain) == 0 and events.rows.shape == (0, 4)
    out = refine_tracks(r, steps=("resolve_swaps",))
    assert out is r
    assert refine_tracks(r, steps=("resolve_swaps", "smooth")).boxes.tobytes() == refine_tracks(
        r, steps=("smooth",)).boxes.tobytes()


def test_identity_camera_warps_change_nothing():
    swapped = two(TALL[:20] + SHORT[20:], SHORT[:20] + TALL[20:])
    warps = np.broadcast_to(np.eye(2, 3), (40, 2, 3))
    np.testing.assert_array_equal(resolve_swaps(swapped, camera_motion=warps).ids,
                                  resolve_swaps(swapped).ids)


@pytest.mark.parametrize(
    ("config", "why"),
    [
        (RefineConfig(swap_margin=1e9), "margin too high to exchange"),
        (RefineConfig(swap_min_iou=0.99), "boxes never overlap that much"),
        (RefineConfig(swap_min_rows=25), "fragments too short"),
        (RefineConfig(swap_max_overlap=1), "meeting longer than allowed"),
    ],
)
def test_settings_that_leave_the_swap(config, why):
    swapped = two(TALL[:20] + SHORT[20:], SHORT[:20] + TALL[20:])
    assert resolve_swaps(swapped, config=config) is swapped, why


def test_margin_is_the_chi_square_8_dof_95_quantile():
    # even degrees of freedom: survival = exp(-x / 2) sum_{i < k / 2} (x / 2)^i / i!
    x = CHI2_8DOF_95 / 2
    assert math.exp(-x) * sum(x**i / math.factorial(i) for i in range(4)) == pytest.approx(0.05)
    assert RefineConfig().swap_margin == CHI2_8DOF_95


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("swap_min_iou", 0.0, r"RefineConfig.swap_min_iou must be in \(0, 1\], got 0.0"),
        ("swap_margin", -1.0, r"RefineConfig.swap_margin must be >= 0, got -1.0"),
        ("swap_context", -1, r"RefineConfig.swap_context must be an int >= 0, got -1"),
    ],
)
def test_config_mistakes(field, value, message):
    with pytest.raises(ValueError, match=message):
        RefineConfig(**{field: value})


def test_step_order():
    assert parse_steps("stitch,resolve_swaps,smooth") == ("stitch", "resolve_swaps", "smooth")
    with pytest.raises(Exception, match="out of order: they run as "
                                        "stitch,resolve_swaps,interpolate,smooth"):
        parse_steps("smooth,resolve_swaps")


def write_swapped(path: Path) -> Path:
    boxes = TALL[:20] + SHORT[20:] + SHORT[:20] + TALL[20:]
    lines = [f"{f},{i},{b[0]},{b[1]},{b[2] - b[0]},{b[3] - b[1]},0.9,-1,-1,-1"
             for f, i, b in zip(FRAMES * 2, [1] * 40 + [2] * 40, boxes, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_refine_resolves_swaps(tmp_path, capsys):
    res = write_swapped(tmp_path / "MOT17-09.txt")
    for steps in ("resolve_swaps", "resolve_swaps,smooth"):
        out = tmp_path / f"{steps}.txt"
        code, _, err = run(capsys, "refine", "--results", res, "--output", out, "--steps", steps,
                           "--quiet")
        assert code == 0, err
        rows = read_mot_results(out)
        tall = [int(i) for _, a in rows for i, b in zip(a.ids, a.boxes, strict=True)
                if b[3] - b[1] > 90]
        assert tall == [1] * 40, steps


def test_cli_bad_step_name(tmp_path, capsys):
    res = write_swapped(tmp_path / "MOT17-09.txt")
    code, _, err = run(capsys, "refine", "--results", res, "--output", tmp_path / "o.txt",
                       "--steps", "resolve_swap,smooth")
    assert code == 2
    assert re.search(r"--steps: unknown offline step 'resolve_swap'; did you mean "
                     r"'resolve_swaps'\?", one_error_line(err, "refine")), err
    assert not (tmp_path / "o.txt").exists()

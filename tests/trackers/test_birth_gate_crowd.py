"""The occlusion-aware birth gate (``birth_occlusion_exempt``, issue #29 part 3)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack
from utrack_core.trackers._birth_gate import max_overlap_share, sure_births

BOX = np.array([100.0, 100.0, 150.0, 250.0])  # w = 50, h = 150


def cov_rel(u: float, box: np.ndarray = BOX) -> np.ndarray:
    """Diagonal covariance whose relative uncertainty is exactly `u`."""
    w, h = box[2] - box[0], box[3] - box[1]
    return np.diag([(u * w) ** 2, (u * h) ** 2, (u * w) ** 2, (u * h) ** 2])


def at(dx: float, dy: float = 0.0) -> np.ndarray:
    out: np.ndarray = BOX + np.array([dx, dy, dx, dy])
    return out


def tracker(kind: str, **unc: object) -> ByteTrack | OCSORT:
    base = baseline(kind)  # type: ignore[call-overload]
    cfg = dataclasses.replace(base, uncertainty=UncertaintyConfig(**unc))  # type: ignore[arg-type]
    if kind == "ocsort":
        return OCSORT(dataclasses.replace(cfg, min_hits=1))
    return ByteTrack(cfg)


def frame(boxes: list[np.ndarray], uncs: list[float]) -> Detections:
    covs = np.stack([cov_rel(u, b) for b, u in zip(boxes, uncs, strict=True)])
    return Detections(boxes=np.stack(boxes), scores=np.full(len(boxes), 0.9), covariances=covs)


def _ids_after(kind: str, newcomer: np.ndarray, **unc: object) -> int:
    """Tracks alive after a confident person is tracked and, on frame 2, an uncertain
    (3x the reference) detection `newcomer` appears beside it."""
    t = tracker(kind, birth_max_uncertainty=2.0, **unc)
    t.update(frame([BOX], [0.03]))
    t.update(frame([at(2), newcomer], [0.03, 0.09]))
    return t.num_tracks


# Half of this box lies inside the tracked person's (x 125..175 against 102..152: 27 of 50 px).
OCCLUDED = at(25)
ISOLATED = at(600)


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_uncertain_box_overlapping_a_track_is_born_under_the_new_form_only(kind: str) -> None:
    assert _ids_after(kind, OCCLUDED) == 1  # the plain gate refuses it
    assert _ids_after(kind, OCCLUDED, birth_occlusion_exempt=0.5) == 2
    assert _ids_after(kind, OCCLUDED, birth_occlusion_exempt=0.6) == 1  # 54 % < 60 %


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_isolated_uncertain_box_is_still_refused(kind: str) -> None:
    assert _ids_after(kind, ISOLATED, birth_occlusion_exempt=0.5) == 1
    assert _ids_after(kind, ISOLATED, birth_occlusion_exempt=0.01) == 1


def test_overlap_share_is_intersection_over_own_area() -> None:
    boxes = np.stack([BOX, at(25), at(600)])
    share = max_overlap_share(boxes, np.array([1, 2, 0]), np.zeros((0, 4)))
    np.testing.assert_allclose(share, [25 / 50, 0.0, 25 / 50])
    # a track box that holds the candidate whole, and a candidate never counts itself
    inside = np.array([[0.0, 0.0, 1000.0, 1000.0]])
    np.testing.assert_allclose(max_overlap_share(boxes[2:], np.array([0]), inside), [1.0])
    np.testing.assert_allclose(max_overlap_share(boxes[2:], np.array([0]), np.zeros((0, 4))),
                               [0.0])
    assert max_overlap_share(boxes, np.zeros(0, np.int64), inside).shape == (0,)


def test_sure_births_without_exemption_is_the_plain_gate() -> None:
    ratio = np.array([1.0, 3.0, 2.0, 2.5])
    boxes = np.stack([BOX, at(25), at(300), at(600)])
    births = np.array([0, 1, 2, 3])
    plain = sure_births(births, ratio, 2.0, None, boxes, np.zeros((0, 4)))
    np.testing.assert_array_equal(plain, ratio <= 2.0)
    # exempted: row 1 overlaps row 0 by half; row 3 is isolated
    np.testing.assert_array_equal(
        sure_births(births, ratio, 2.0, 0.5, boxes, np.zeros((0, 4))), [True, True, True, False]
    )


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_default_off_is_bit_for_bit(kind: str) -> None:
    """Exemption 1.0 on a scene without nested boxes changes no output; the default is off."""
    assert UncertaintyConfig().birth_occlusion_exempt is None
    cal = uncertaintytrack(kind, variant="calibrated")  # type: ignore[call-overload]
    assert cal.uncertainty.birth_occlusion_exempt is None
    rng = np.random.default_rng(0)
    scenes = []
    for i in range(12):
        boxes = [at(150 * k + 3 * i) for k in range(5)] + [at(40 + 3 * i, 10)]
        uncs = list(rng.uniform(0.02, 0.12, len(boxes)))
        scenes.append(frame(boxes, uncs))

    def run(unc: UncertaintyConfig) -> list[tuple[list[int], list[float]]]:
        t = ByteTrack(dataclasses.replace(cal, uncertainty=unc)) if kind == "bytetrack" else (
            OCSORT(dataclasses.replace(cal, uncertainty=unc)))
        return [(o.ids.tolist(), o.boxes.ravel().tolist()) for o in map(t.update, scenes)]

    plain = run(cal.uncertainty)
    assert run(dataclasses.replace(cal.uncertainty, birth_occlusion_exempt=1.0)) == plain
    # and the comparison can fail: exempting at any overlap changes the tracks here
    assert run(dataclasses.replace(cal.uncertainty, birth_occlusion_exempt=0.01)) != plain


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, float("nan"), True, "half"])
def test_exemption_is_validated(value: object) -> None:
    with pytest.raises(UtrackError, match=r"birth_occlusion_exempt must lie in \(0, 1\]"):
        UncertaintyConfig(birth_max_uncertainty=2.0, birth_occlusion_exempt=value)  # type: ignore[arg-type]


def test_exemption_without_gate_is_an_inactive_field() -> None:
    need = UncertaintyConfig().inactive_fields("bytetrack")["birth_occlusion_exempt"]
    assert need == "birth_max_uncertainty=VALUE"
    assert "birth_occlusion_exempt" not in UncertaintyConfig(
        birth_max_uncertainty=2.0).inactive_fields("ocsort")


# ------------------------------------------------------------ through the command line


def _cli_detections(tmp_path: Path) -> Path:
    """Three frames: a tracked person and, from frame 2, an uncertain box half inside it."""
    from utrack_core.io import write_detections

    frames = [(1, frame([BOX], [0.03]))] + [
        (f, frame([at(2 * f), at(25 + 2 * f)], [0.03, 0.09])) for f in (2, 3, 4)
    ]
    path = tmp_path / "dets.txt"
    write_detections(path, frames)
    return path


def test_cli_runs_the_exemption_and_refuses_a_bad_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from utrack_core.cli import main

    dets = _cli_detections(tmp_path)
    base = ["track", "--tracker", "ut-ocsort", "--variant", "calibrated", "--detections",
            str(dets), "--set", "min_hits=1"]
    assert main([*base, "--output", str(tmp_path / "plain.txt")]) == 0
    assert main([*base, "--output", str(tmp_path / "exempt.txt"),
                 "--set", "uncertainty.birth_occlusion_exempt=0.5"]) == 0
    ids = {p: {line.split(",")[1] for line in (tmp_path / p).read_text().splitlines()}
           for p in ("plain.txt", "exempt.txt")}
    assert len(ids["plain.txt"]) == 1 and len(ids["exempt.txt"]) == 2
    capsys.readouterr()
    assert main([*base, "--output", str(tmp_path / "bad.txt"),
                 "--set", "uncertainty.birth_occlusion_exempt=1.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["utrack track: error: birth_occlusion_exempt must lie in (0, 1] or be None, "
                   "got 1.5"]
    assert not (tmp_path / "bad.txt").exists()

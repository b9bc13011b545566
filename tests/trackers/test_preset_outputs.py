"""The presets' outputs on the bundled sample, pinned: ``variant="paper"`` must not drift.

Each digest hashes every field a user reads, frame by frame: ids, boxes *and* output
covariances (STYLE rule 32; the covariances joined after a planted 20 % error in them
passed every test). They pin the NumPy kernels' output (``backend=numpy``) for every preset
of :mod:`utrack_core.presets`: the baselines, and UncertaintyTrack's paper (as published and
``released``) and calibrated variants, on both datasets' settings. Any change to a paper
or baseline preset's output is a regression (STYLE rule 28); a deliberate change of a
pinned preset is announced in the changelog with its before/after numbers.

To regenerate after a deliberate change (the current code is the reference):
``PYTHONPATH=src python -m tests.trackers.test_preset_outputs`` prints ``EXPECTED``.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np
import pytest

from utrack_core.calibration import apply_to_detections, load_model
from utrack_core.cli.demo import sample_dir
from utrack_core.io import iter_frames, read_detections, read_seqinfo
from utrack_core.io.runner import build_tracker, track_frames, tracker_config
from utrack_core.presets import VARIANTS

SINGLE_BACKEND = True  # one backend: the digest pins the NumPy kernels' exact output

#: Rounding before hashing: boxes to 1e-4 px, covariances to 1e-3 px^2. Far coarser than
#: the rounding-level differences of an equivalent computation (1e-12 relative), far finer
#: than any change worth noticing.
BOX_DECIMALS, COV_DECIMALS = 4, 3

#: "tracker/dataset[/variant]" -> digest; ``variant="paper"`` is the published preset, and
#: "paper-released" the same with ``released=True``. Baselines have no variant. On this
#: one-class sample the bdd100k baselines and calibrated variants (class-aware, MOT17's
#: thresholds) equal their mot17 digests. Since session 17 the calibrated OC-SORT equals
#: the OC-SORT baseline here: its gate's 18 tentative track-frames are confirmed on the
#: frames an ordinary birth would be shown, and its re-find gate passes no pair on these
#: 262 frames (test_the_calibrated_ocsort_uses_its_gate_on_the_sample pins the tentative
#: tracks; tests/trackers/test_birth_persistence.py and test_occlusion.py the mechanisms).
#: Session 19 changed the calibrated ByteTrack deliberately (``covariance_scale="guarded"``:
#: 27ffb7a8... before; on the sample the guard fires on some frames, HOTA 68.11 -> 68.09).
EXPECTED = {
    "bytetrack/mot17":
        "617d66c923a6430e0b7a08a38755a9874b20069689267e21ee4002b4d4fa3cf8",
    "ut-bytetrack/mot17/paper":
        "1319b59a73281dd7db4fecfe030316a1933ec906b6196f853f5f8a42495eedd8",
    "ut-bytetrack/mot17/calibrated":
        "3412e274e3aaed2d617141e3c55720d04fdd5a6eff4ece5c1775271b83c620c3",
    "ut-bytetrack/mot17/paper-released":
        "c19d42234711ef6a9a7405a4bd76073869fde949c00ef69a76164720cbc9533a",
    "bytetrack/bdd100k":
        "617d66c923a6430e0b7a08a38755a9874b20069689267e21ee4002b4d4fa3cf8",
    "ut-bytetrack/bdd100k/paper":
        "d3f4ee50043333a6ae8dacdf71b610eb22a92eb6f972b630361ce5390b00f494",
    "ut-bytetrack/bdd100k/calibrated":
        "3412e274e3aaed2d617141e3c55720d04fdd5a6eff4ece5c1775271b83c620c3",
    "ut-bytetrack/bdd100k/paper-released":
        "2b2af12975b948adb1da8727c914be91033628e5a5664c63b7727c8e05ab9342",
    "ocsort/mot17":
        "f60e944b512228accf5131f192a208dfe2e69b35db66ba3d5a624f77f846f573",
    "ut-ocsort/mot17/paper":
        "0c0765c947811c2e6409f5a948de1884bee19103ca511cc97a877195a96ce0a9",
    "ut-ocsort/mot17/calibrated":
        "f60e944b512228accf5131f192a208dfe2e69b35db66ba3d5a624f77f846f573",
    "ut-ocsort/mot17/paper-released":
        "c4050ae36953876b9854767563341252ab2431c58551f774fd4adeeefb2a9242",
    "ocsort/bdd100k":
        "f60e944b512228accf5131f192a208dfe2e69b35db66ba3d5a624f77f846f573",
    "ut-ocsort/bdd100k/paper":
        "339769029004f93ade6e071fe3c9152cdb8f77381b8fc383cb44f778a2af8b58",
    "ut-ocsort/bdd100k/calibrated":
        "f60e944b512228accf5131f192a208dfe2e69b35db66ba3d5a624f77f846f573",
    "ut-ocsort/bdd100k/paper-released":
        "6570cb80b3750cfb2fe0ceb56f54b81fc4d757752fb7e266082dacfad99313d0",
}


@functools.cache  # read once per session: Detections are immutable
def _frames():
    src = sample_dir()
    info = read_seqinfo(src / "seqinfo.ini")
    model = load_model(src / "covariance_model.json")
    size = (float(info.im_width), float(info.im_height))
    return [
        (f, apply_to_detections(model, d, size))
        for f, d in iter_frames(read_detections(src / "det.txt"), 1, info.seq_length)
    ]


def _preset(key: str) -> tuple[str, str, str, bool]:
    """``(tracker, dataset, variant, released)`` of an EXPECTED key."""
    name, dataset, *rest = key.split("/")
    variant = rest[0] if rest else "paper"
    return name, dataset, variant.removesuffix("-released"), variant.endswith("-released")


def digest(key: str) -> str:
    name, dataset, variant, released = _preset(key)
    cfg = tracker_config(
        name, dataset=dataset, variant=variant, released=released,  # type: ignore[arg-type]
        overrides=["solver=numpy", "backend=numpy"],
    )
    h = hashlib.sha256()
    for frame, tracks in track_frames(build_tracker(cfg), _frames()):
        h.update(np.int64(frame).tobytes())
        h.update(tracks.ids.astype(np.int64).tobytes())
        h.update(np.round(tracks.boxes, BOX_DECIMALS).tobytes())
        # + 0.0 turns a rounded -0.0 into 0.0: the sign of a zero is not an output change.
        h.update((np.round(tracks.covariances, COV_DECIMALS) + 0.0).tobytes())
    return h.hexdigest()


def _keys() -> list[str]:
    keys = []
    for tracker in ("bytetrack", "ocsort"):
        for dataset in ("mot17", "bdd100k"):
            keys.append(f"{tracker}/{dataset}")
            keys += [f"ut-{tracker}/{dataset}/{v}" for v in (*VARIANTS, "paper-released")]
    return keys


def test_every_preset_is_pinned() -> None:
    assert sorted(EXPECTED) == sorted(_keys())


@pytest.mark.parametrize("key", list(EXPECTED))
def test_preset_output_is_pinned(key: str) -> None:
    assert digest(key) == EXPECTED[key]


def test_the_calibrated_ocsort_uses_its_gate_on_the_sample() -> None:
    """Its digest equals the baseline's here, so pin what tells the two apart: the birth
    gate's tentative tracks (track-frames) and the re-find stage's gate, both live."""
    cfg = tracker_config("ut-ocsort", dataset="mot17", variant="calibrated",
                         overrides=["solver=numpy", "backend=numpy"])
    tracker = build_tracker(cfg)
    tentative = 0
    for _, d in _frames():
        tracker.update(d)
        tentative += int(tracker._store.tentative.sum())
    assert tentative == 18
    assert cfg.uncertainty.refind_gate is not None


if __name__ == "__main__":  # regenerate EXPECTED (see the module docstring)
    print("EXPECTED = {")
    for key in _keys():
        print(f'    "{key}":\n        "{digest(key)}",')
    print("}")

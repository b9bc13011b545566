"""The presets' outputs on the bundled sample, pinned: ``variant="paper"`` must not drift.

The digests were recorded from the code after the tau2-on-births fix (SPEC 2: on an empty
tracker births pass tau1 alone), which changed the paper presets' output once on purpose
(docs/results_mot17.md); any later change to them is a regression. The calibrated
variant is pinned as well, so that its documented numbers stay reproducible.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from utrack_core.calibration import apply_to_detections, load_model
from utrack_core.cli.demo import sample_dir
from utrack_core.io import iter_frames, read_detections, read_seqinfo
from utrack_core.runner import build_tracker, track_frames, tracker_config

SINGLE_BACKEND = True  # one backend: the digest pins the NumPy kernels' exact output

EXPECTED = {
    ("ut-bytetrack", "paper"):
        "c97bfa2dcd82210f6486139233b3e43c4ac12463b26b69ef30a06318686a56b9",
    ("ut-ocsort", "paper"):
        "6650770578cb2286527a1d7b8a085e42a59f48bf192e90aca19248cf2ce489dc",
    ("ut-bytetrack", "calibrated"):
        "8c05a2d03cd5f06a9ac59a69979e10097e9a03a9ecb50d3285c0fd21d1914a86",
    ("ut-ocsort", "calibrated"):
        "97486d2ac586a70f380eb6862a59138d6904ff950295a938e68c0422cf8f1eff",
}


def _frames():
    src = sample_dir()
    info = read_seqinfo(src / "seqinfo.ini")
    model = load_model(src / "covariance_model.json")
    size = (float(info.im_width), float(info.im_height))
    return [
        (f, apply_to_detections(model, d, size))
        for f, d in iter_frames(read_detections(src / "det.txt"), 1, info.seq_length)
    ]


def digest(name: str, variant: str) -> str:
    h = hashlib.sha256()
    tracker = build_tracker(tracker_config(name, variant=variant, overrides=["solver=numpy"]))
    for frame, tracks in track_frames(tracker, _frames()):
        h.update(np.int64(frame).tobytes())
        h.update(tracks.ids.astype(np.int64).tobytes())
        h.update(np.round(tracks.boxes, 4).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize(("name", "variant"), list(EXPECTED))
def test_preset_output_is_pinned(name: str, variant: str) -> None:
    assert digest(name, variant) == EXPECTED[(name, variant)]

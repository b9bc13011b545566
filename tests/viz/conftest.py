"""Fixtures of the picture tests: the bundled sample and the shared PETS09 data."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
PETS_VIDEO = SHARED / "data" / "opencv-samples" / "vtest.avi"
PETS_GT = SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1" / "gt" / "gt.txt"
PETS_DETS = SHARED / "data" / "MOT15" / "detections" / "sort_frcnn" / "PETS09-S2L1" / "det.txt"
SAMPLE = Path(__file__).resolve().parents[2] / "src" / "utrack_core" / "data" / "sample"


@pytest.fixture
def pets() -> dict[str, Path]:
    """vtest.avi (PETS09-S2L1) with its MOT15 gt and SORT detections, or skip."""
    for path in (PETS_VIDEO, PETS_GT, PETS_DETS):
        if not path.is_file():
            pytest.skip(f"needs {path} (the team's shared data folder beside the repository)")
    return {"video": PETS_VIDEO, "gt": PETS_GT, "dets": PETS_DETS}


@pytest.fixture
def sample_dir() -> Path:
    """The bundled MOT17-09 sample (``src/utrack_core/data/sample``)."""
    return SAMPLE

"""Fixtures of the evaluation tests: the shared data folder (``../shared`` of the repo root)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
REFERENCE = SHARED / "reference"
MOT17_TRAIN = SHARED / "data" / "MOT17" / "train"
BDD_SAMPLE = SHARED / "data" / "BDD100K" / "box_track_sample"


def _need(path: Path, what: str) -> Path:
    if not path.exists():
        pytest.skip(f"{what} not found at {path} (the shared data folder is absent)")
    return path


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """``shared/reference``: TrackEval oracle numbers, gt_val_half, reference results."""
    _need(REFERENCE / "trackeval_summary.json", "reference TrackEval summary")
    return _need(REFERENCE / "gt_val_half", "reference gt_val_half").parent


@pytest.fixture(scope="session")
def mot17_train() -> Path:
    """``shared/data/MOT17/train``: gt.txt + seqinfo.ini of the 7 train sequences."""
    return _need(MOT17_TRAIN, "MOT17 train ground truth")


@pytest.fixture(scope="session")
def bdd_sample() -> Path:
    """``shared/data/BDD100K/box_track_sample``: one Scalabel video, labels + predictions."""
    _need(BDD_SAMPLE / "track_predictions.json", "BDD100K sample predictions")
    return _need(BDD_SAMPLE / "track_sample_anns.json", "BDD100K sample labels").parent

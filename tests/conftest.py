"""Shared test fixtures: the location of ../shared and a header with library versions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
# the team's shared data folder: $UTRACK_SHARED_DIR, else ../shared (docs/index.md, "Data")
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", REPO.parent / "shared"))


def pytest_report_header(config: pytest.Config) -> list[str]:
    lines = [f"numpy {np.__version__}"]
    for name in ("scipy", "lap", "torch", "trackeval"):
        try:
            mod = __import__(name)
            lines.append(f"{name} {getattr(mod, '__version__', '?')}")
        except ImportError:
            lines.append(f"{name} not installed")
    lines.append(
        f"shared data: {SHARED if SHARED.is_dir() else 'absent (tests that need it skip)'}"
    )
    return [", ".join(lines)]


def shared_path(*parts: str) -> Path:
    """Path under ../shared, or skip the test with a clear reason when it is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs {path} (the team's shared data folder: ../shared beside the "
                    "repository, or $UTRACK_SHARED_DIR)")
    return path


def write_video(path: Path, frames: list[np.ndarray]) -> None:
    """Write BGR frames as a small MJPG ``.avi`` (needs opencv-python-headless)."""
    import cv2

    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (w, h))
    for frame in frames:
        writer.write(frame)
    writer.release()

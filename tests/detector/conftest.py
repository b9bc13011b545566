"""Fixtures of the probyolox tests.

Real data lives in ``../shared`` next to the repository (or ``$UTRACK_SHARED_DIR``); tests
that need it skip with the reason when it is absent. The converted COCO YOLOX-nano is built
once per session from the bundled ONNX export (needs the ``onnx`` package).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", ROOT.parent / "shared"))
ONNX_PATH = SHARED / "models" / "yolox_nano_coco" / "yolox_nano.onnx"
VTEST_PATH = SHARED / "data" / "opencv-samples" / "vtest.avi"
PETS_GT_PATH = SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1" / "gt" / "gt.txt"


def pytest_report_header(config: pytest.Config) -> str:
    import numpy as np

    try:
        import torch

        torch_version = torch.__version__
    except ImportError:
        torch_version = "not installed (probyolox tests skip)"
    return f"probyolox: numpy {np.__version__}, torch {torch_version}, shared data {SHARED}"


@pytest.fixture(scope="session")
def onnx_path() -> Path:
    if not ONNX_PATH.is_file():
        pytest.skip(f"the YOLOX-nano ONNX export is not at {ONNX_PATH} (../shared/models)")
    return ONNX_PATH


@pytest.fixture(scope="session")
def vtest_path() -> Path:
    if not VTEST_PATH.is_file():
        pytest.skip(f"the PETS09 video is not at {VTEST_PATH} (../shared/data)")
    pytest.importorskip("cv2", reason="reading videos needs opencv-python-headless")
    return VTEST_PATH


@pytest.fixture(scope="session")
def pets_gt_path() -> Path:
    if not PETS_GT_PATH.is_file():
        pytest.skip(f"the PETS09-S2L1 ground truth is not at {PETS_GT_PATH} (../shared/data)")
    return PETS_GT_PATH


@pytest.fixture(scope="session")
def nano_checkpoint(onnx_path: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The COCO YOLOX-nano converted from ONNX at test time, saved as a checkpoint."""
    pytest.importorskip("torch")
    pytest.importorskip("onnx", reason="converting the ONNX export needs the 'onnx' package")
    from probyolox.checkpoint import save_checkpoint
    from probyolox.onnx_convert import convert_onnx

    result = convert_onnx(onnx_path)
    path = tmp_path_factory.mktemp("ckpt") / "yolox_nano_coco.pth"
    save_checkpoint(
        path,
        result.state_dict,
        model_config=result.model_config,
        class_names=result.class_names,
        metadata=result.metadata,
    )
    return path


@pytest.fixture(scope="session")
def vtest_frames(vtest_path: Path) -> list:
    """The first three frames of vtest.avi (BGR uint8)."""
    import cv2

    capture = cv2.VideoCapture(str(vtest_path))
    frames = []
    for _ in range(3):
        ok, image = capture.read()
        assert ok
        frames.append(image)
    capture.release()
    return frames

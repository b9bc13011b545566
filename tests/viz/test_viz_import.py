"""``utrack_core.viz`` is optional and lazy: no drawing library at import time."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_core_does_not_import_viz_and_viz_imports_no_drawing_library() -> None:
    code = (
        "import sys, utrack_core; assert 'utrack_core.viz' not in sys.modules; "
        "import utrack_core.viz; bad = {'PIL', 'cv2', 'matplotlib'} & "
        "{m.split('.')[0] for m in sys.modules}; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_pillow_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np

    from utrack_core.viz import draw_boxes

    monkeypatch.setitem(sys.modules, "PIL", None)  # makes `from PIL import ...` fail
    with pytest.raises(ImportError, match=r"pip install 'utrack-core\[draw\]'"):
        draw_boxes(np.zeros((4, 4, 3), np.uint8), [[0, 0, 1, 1]])


def test_missing_opencv_names_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    from utrack_core.viz import VideoFrames

    video = tmp_path / "v.avi"
    video.write_bytes(b"x")
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(ImportError, match=r"reading a video needs OpenCV.*utrack-core\[draw\]"):
        VideoFrames(video)


def test_public_names_exist() -> None:
    import utrack_core.viz as viz

    for name in viz.__all__:
        assert hasattr(viz, name), name

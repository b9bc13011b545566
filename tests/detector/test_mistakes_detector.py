"""Issue #26: ``probyolox`` mistakes: a text file as the source, torch missing, and the
thread count of ``--workers``.

Real files in ``tmp_path``, ``main(argv)`` in-process (a subprocess where the import itself
is under test); a mistake exits non-zero with one line naming the file and the fix.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from utrack_core.parallel import ParallelConfig

from ..conftest import REPO, write_video

CKPT = "pets09-person"  # bundled with the package
TORCH_HINT = (
    "probyolox needs PyTorch: pip install torch==2.13.0 (the probyolox distribution "
    "requires it: pip install ./packages/probyolox from a checkout)"
)


def _detect(source: Path, output: Path, *extra: str) -> list[str]:
    return ["detect", "--checkpoint", CKPT, "--source", str(source), "--output", str(output),
            "--input-size", "320", "--no-progress", *extra]  # fmt: skip


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("probyolox: error: "), err
    assert "Traceback" not in err and "[Errno" not in err, err
    return lines[0]


# ------------------------------------------------------------- --source <not a video>
def test_detect_refuses_a_detection_file_as_the_source(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    from probyolox.cli import main

    # a MOT det.txt: OpenCV's FFmpeg renders it as 640x400 pictures of text, and this
    # command wrote a detection file of that with exit 0
    source = tmp_path / "dets.txt"
    source.write_text("".join(f"{f},-1,10,20,30,40,0.9,-1,-1,-1\n" for f in range(1, 300)))
    out = tmp_path / "out.txt"
    assert main(_detect(source, out)) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith(f"probyolox: error: {source}: not a video or an image (ending '.txt'")
    assert line.endswith("; give a video, an image or a folder of images")
    assert not out.exists() and not out.with_name("out.txt.partial").exists()


def test_detect_refuses_a_video_ending_that_holds_no_video(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    pytest.importorskip("cv2", reason="reading videos needs OpenCV")
    from probyolox.cli import main

    source = tmp_path / "clip.mp4"
    source.write_text("frame,id,x,y,w,h\n" * 100)
    assert main(_detect(source, tmp_path / "out.txt")) == 1
    assert f"{source}: cannot open video" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "out.txt").exists()


def test_detect_reads_a_single_image_as_one_frame(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    cv2 = pytest.importorskip("cv2", reason="reading images needs OpenCV")
    from probyolox.cli import main

    image = tmp_path / "one.png"
    cv2.imwrite(str(image), np.full((96, 128, 3), 90, dtype=np.uint8))
    assert main(_detect(image, tmp_path / "out.txt")) == 0
    assert capsys.readouterr().out.startswith(f"wrote {tmp_path / 'out.txt'}: 1 frames, ")


# ------------------------------------------------------------------------ torch missing
BLOCK_TORCH = """
import sys
class _NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError(f"No module named {name!r}")
        return None
sys.meta_path.insert(0, _NoTorch())
"""


def test_console_script_without_torch_prints_the_hint_alone(tmp_path: Path) -> None:
    # the console script runs `from probyolox.cli import main; main()`: before, importing the
    # package raised, and Python printed two chained tracebacks above the hint
    (tmp_path / "sitecustomize.py").write_text(BLOCK_TORCH)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(REPO / "src")])}
    for argv in (["detect", "-c", CKPT, "-s", "v.avi", "-o", "d.txt"], ["--help"]):
        proc = subprocess.run(
            [sys.executable, "-c", "import sys; from probyolox.cli import main; "
             "sys.exit(main(sys.argv[1:]))", *argv],
            capture_output=True, text=True, env=env, cwd=tmp_path, check=False,
        )  # fmt: skip
        assert proc.returncode == 1, proc.stderr
        assert proc.stderr == f"probyolox: error: {TORCH_HINT}\n"
        assert proc.stdout == ""
    # the library: the package imports (errors, version); a torch-backed name raises the hint
    code = ("import probyolox\nprint(probyolox.SourceError.__name__)\n"
            "try:\n    from probyolox import Detector\nexcept ImportError as e:\n    print(e)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"SourceError\n{TORCH_HINT}\n"


def test_main_without_torch_in_process(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from probyolox.cli import main

    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` raises ImportError
    assert main(["detect", "-c", CKPT, "-s", "v.avi", "-o", "d.txt"]) == 1
    assert capsys.readouterr().err == f"probyolox: error: {TORCH_HINT}\n"


def test_the_hint_pins_the_torch_of_the_detector_distribution() -> None:
    from probyolox.errors import TORCH_MISSING

    pyproject = (REPO / "packages" / "probyolox" / "pyproject.toml").read_text()
    assert TORCH_MISSING == TORCH_HINT
    assert '"torch==2.13.0"' in pyproject


# ----------------------------------------------------------- --workers: threads per worker
@pytest.mark.parametrize(
    ("threads", "parallel", "sources", "expected"),
    [
        (None, ParallelConfig(workers=2), 5, 4),  # 8 cores shared by 2 workers
        (None, ParallelConfig(workers=3), 5, 2),  # 8 // 3
        (None, ParallelConfig(workers=16), 20, 1),  # never 0
        (None, ParallelConfig(workers=4), 1, 8),  # one source: one worker runs
        (3, ParallelConfig(workers=2), 5, 3),  # --threads wins
    ],
)
def test_worker_threads_share_the_cores(
    monkeypatch: pytest.MonkeyPatch,
    threads: int | None,
    parallel: ParallelConfig,
    sources: int,
    expected: int,
) -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    from probyolox import cli

    monkeypatch.setattr(cli, "_available_cores", lambda: 8)
    assert cli._worker_threads(threads, parallel, sources) == expected


def test_serial_and_ray_keep_the_callers_thread_count(monkeypatch: pytest.MonkeyPatch) -> None:
    torch = pytest.importorskip("torch", reason="probyolox needs torch")
    from probyolox import cli

    monkeypatch.setattr(cli, "_available_cores", lambda: 8)
    ray = ParallelConfig(workers=2, ray_address="local")
    for parallel in (ParallelConfig(), ray):
        assert cli._worker_threads(None, parallel, 5) == torch.get_num_threads()


def test_workers_files_equal_single_runs_on_the_shared_thread_count(
    vtest_frames: list, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    from probyolox import cli

    videos = tmp_path / "videos"
    videos.mkdir()
    write_video(videos / "a.avi", vtest_frames[:1])
    write_video(videos / "b.avi", vtest_frames[1:2])
    share = str(cli._worker_threads(None, ParallelConfig(workers=2), 2))
    single = tmp_path / "single"
    for name in ("a", "b"):
        args = _detect(videos / f"{name}.avi", single / f"{name}.txt", "--threads", share)
        assert cli.main(args) == 0
    assert cli.main(_detect(videos, tmp_path / "w2", "--workers", "2")) == 0  # no --threads
    assert "2 of 2 source(s) detected" in capsys.readouterr().out
    for name in ("a", "b"):
        assert (tmp_path / "w2" / f"{name}.txt").read_bytes() == (
            single / f"{name}.txt").read_bytes()  # fmt: skip

"""``probyolox detect --source DIR`` over a folder of videos/image folders, with --workers.

Ray (``--ray``) is tested in tests/parallel/.
"""

from __future__ import annotations

from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.batch import find_sources  # noqa: E402
from probyolox.cli import main  # noqa: E402
from probyolox.errors import SourceError  # noqa: E402

from ..conftest import write_video  # noqa: E402

CKPT = "pets09-person"  # bundled with the package
# the thread count changes the last bits (batch.py); the same count gives the same bytes
ONE = ("--threads", "1")


def _args(source: Path, output: Path, *extra: str) -> list[str]:
    # 320 px keeps the tests fast
    return ["detect", "--checkpoint", CKPT, "--source", str(source), "--output", str(output),
            "--input-size", "320", *extra]  # fmt: skip


@pytest.fixture(scope="module")
def two_videos(vtest_frames: list, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with two short videos (2 and 1 frames of vtest.avi) and a stray file."""
    folder = tmp_path_factory.mktemp("videos")
    write_video(folder / "a.avi", vtest_frames[:2])
    write_video(folder / "b.avi", vtest_frames[2:3])
    (folder / "notes.md").write_text("not a video")
    return folder


@pytest.fixture(scope="module")
def single_runs(two_videos: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Each video detected on its own (the reference of the folder runs), on 1 thread."""
    out = tmp_path_factory.mktemp("single")
    for name in ("a", "b"):
        args = _args(two_videos / f"{name}.avi", out / f"{name}.txt", "--no-progress", *ONE)
        assert main(args) == 0
    return out


def test_workers_write_each_file_as_a_run_on_that_video_alone(
    two_videos: Path, single_runs: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "out"
    assert main(_args(two_videos, out, "--workers", "2", *ONE)) == 0
    captured = capsys.readouterr()
    assert "2 of 2 source(s) detected, 0 already finished, 0 failed" in captured.out
    assert f"ignored {two_videos / 'notes.md'}: not a video" in captured.err
    for name in ("a", "b"):
        assert (out / f"{name}.txt").read_bytes() == (single_runs / f"{name}.txt").read_bytes()
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]  # no .partial left
    # resume: finished sources are skipped (serial this time; same files)
    (out / "b.txt").unlink()
    assert main(_args(two_videos, out, "--no-progress", *ONE)) == 0
    assert "1 of 2 source(s) detected, 1 already finished" in capsys.readouterr().out
    assert (out / "b.txt").read_bytes() == (single_runs / "b.txt").read_bytes()


def test_folder_errors(two_videos: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    video = two_videos / "a.avi"
    assert main(_args(video, tmp_path / "x.txt", "--workers", "2")) == 1
    assert "is one sequence" in capsys.readouterr().err
    assert main(_args(two_videos, tmp_path / "o", "--gpus-per-worker", "1")) == 1
    assert "--gpus-per-worker needs --ray" in capsys.readouterr().err
    (tmp_path / "file.txt").write_text("")
    assert main(_args(two_videos, tmp_path / "file.txt")) == 1
    assert "--output must be a folder" in capsys.readouterr().err
    # a bad setting fails once, before any worker starts
    assert main(_args(two_videos, tmp_path / "o", "--workers", "2", "--classes", "persn")) == 1
    assert "did you mean 'person'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_find_sources(tmp_path: Path) -> None:
    (tmp_path / "b.mp4").write_bytes(b"")
    (tmp_path / "seq").mkdir()
    (tmp_path / "seq" / "000001.jpg").write_bytes(b"")
    (tmp_path / "empty").mkdir()
    (tmp_path / ".hidden.avi").write_bytes(b"")
    found = find_sources(tmp_path)
    assert found.sources == [("b", tmp_path / "b.mp4"), ("seq", tmp_path / "seq")]
    assert found.ignored == [tmp_path / "empty"]
    (tmp_path / "seq.avi").write_bytes(b"")
    with pytest.raises(SourceError, match=r"would both write seq\.txt; rename one"):
        find_sources(tmp_path)
    with pytest.raises(SourceError, match="holds no images, no videos"):
        find_sources(tmp_path / "empty")

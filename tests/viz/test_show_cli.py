"""``utrack show`` end to end: a blank canvas, the real PETS09 video, bad inputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.cli import main
from utrack_core.io import Annotations, read_mot_ground_truth, write_detections, write_mot_results
from utrack_core.viz import colors
from utrack_core.viz.render import score_shades

pytest.importorskip("PIL", reason="drawing needs Pillow (pip install 'utrack-core[draw]')")

REPO = Path(__file__).resolve().parents[2]


def utrack(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "utrack_core.cli", *map(str, args)],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )


def load(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def has(img: np.ndarray, color: tuple[int, int, int]) -> int:
    return int((img == np.array(color, np.uint8)).all(axis=2).sum())


@pytest.fixture
def det_file(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    pairs = []
    for f in (1, 2, 3):
        boxes = np.array([[20.0 + 5 * f, 30.0, 60.0 + 5 * f, 110.0], [120.0, 40.0, 160.0, 120.0]])
        a = rng.normal(size=(2, 4, 4))
        covs = a @ a.swapaxes(1, 2) + 4.0 * np.eye(4)
        pairs.append((f, Detections(boxes=boxes, scores=[0.9, 0.6], covariances=covs)))
    path = tmp_path / "dets.txt"
    write_detections(path, pairs)
    return path


def test_blank_canvas_png(tmp_path: Path, det_file: Path) -> None:
    out = tmp_path / "pics" / "frame2.png"
    proc = utrack("show", "--detections", det_file, "--size", 200, 150, "--frames", 2,
                  "--relaxed", "--output", out)
    assert proc.returncode == 0, proc.stderr
    img = load(out)
    assert img.shape == (150, 200, 3)
    background = (img == np.array(colors.BACKGROUND, np.uint8)).all(axis=2)
    assert 0.02 < 1 - background.mean() < 0.9  # something drawn, not everything
    assert has(img, score_shades(np.array([0.9]))[0]) > 100  # the score-0.9 box
    assert has(img, colors.ELLIPSE) > 20 and has(img, colors.RELAXED) > 20
    assert "blank 200x150 canvas" in proc.stderr


def test_blank_canvas_sized_from_the_boxes_and_no_ellipses(
    tmp_path: Path, det_file: Path
) -> None:
    out = tmp_path / "f.png"
    assert main(["show", "--detections", str(det_file), "--no-ellipses", "--quiet",
                 "--output", str(out)]) == 0
    img = load(out)
    assert img.shape == (120 + 16, 160 + 16, 3)  # largest x2, y2 plus the margin
    assert has(img, colors.ELLIPSE) == 0 and has(img, score_shades(np.array([0.9]))[0]) > 100


def test_folder_and_video_outputs(tmp_path: Path, det_file: Path) -> None:
    folder = tmp_path / "frames"
    assert main(["show", "--detections", str(det_file), "--size", "180", "140", "--quiet",
                 "--output", str(folder)]) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["000001.png", "000002.png",
                                                         "000003.png"]
    pytest.importorskip("cv2", reason="video output needs OpenCV")
    from utrack_core.viz import VideoFrames

    video = tmp_path / "v.mp4"
    assert main(["show", "--detections", str(det_file), "--size", "180", "140", "--quiet",
                 "--frames", "2:", "--scale", "0.5", "--output", str(video)]) == 0
    with VideoFrames(video) as src:
        assert (src.length, src.width, src.height) == (2, 90, 70)


def test_image_folder_background_and_plot(tmp_path: Path, det_file: Path) -> None:
    from utrack_core.viz import write_png

    images = tmp_path / "img1"
    images.mkdir()
    for i in range(3):
        write_png(images / f"{i + 1:06d}.jpg.png", np.full((140, 180, 3), 90, np.uint8))
    gt = tmp_path / "gt.txt"
    gt.write_text("".join(f"{f},1,{20 + 5 * f + 1},31,40,80,1,1,1\n" for f in (1, 2, 3)))
    out, plot = tmp_path / "f.png", tmp_path / "plot.png"
    assert main(["show", "--detections", str(det_file), "--gt", str(gt), "--images",
                 str(images), "--frames", "3", "--output", str(out), "--plot", str(plot),
                 "--quiet"]) == 0
    img = load(out)
    assert img.shape == (140, 180, 3) and img[70, 175].tolist() == [90, 90, 90]
    assert has(img, colors.GROUND_TRUTH) > 20  # gt without results: grey dashed boxes
    assert load(plot).shape == (480, 640, 3)


def test_real_video_with_errors(tmp_path: Path, pets: dict[str, Path]) -> None:
    pytest.importorskip("cv2", reason="reading vtest.avi needs OpenCV")
    from utrack_core.viz import VideoFrames

    # results: the gt of frames 1-3 with one person dropped in frame 2 and the ids of the
    # first two people exchanged in frame 3, so FN and IDSW must show
    gt = dict(read_mot_ground_truth(pets["gt"], frames=range(1, 4)))
    rows = []
    for f in (1, 2, 3):
        g = gt[f]
        keep = np.ones(len(g), bool)
        ids = g.ids.copy()
        if f == 2:
            keep[0] = False
        if f == 3:
            ids[[0, 1]] = ids[[1, 0]]
        rows.append((f, Annotations(ids=ids[keep], boxes=g.boxes[keep])))
    results = tmp_path / "res.txt"
    write_mot_results(results, rows)
    out = tmp_path / "pets"
    proc = utrack("show", "--video", pets["video"], "--gt", pets["gt"], "--results", results,
                  "--detections", pets["dets"], "--frames", "1:3", "--output", out)
    assert proc.returncode == 0, proc.stderr
    assert "2 IDSW" in proc.stderr and "1 FN" in proc.stderr  # frames 1-3 summary
    names = sorted(p.name for p in out.iterdir())
    assert names == ["000001.png", "000002.png", "000003.png"]
    with VideoFrames(pets["video"]) as video:
        raw = video.read(2)  # video index 2 = file frame 3
    img = load(out / "000003.png")
    assert img.shape == (576, 768, 3)
    assert has(img, colors.ID_SWITCH) > 50 and has(load(out / "000002.png"),
                                                    colors.FALSE_NEGATIVE) > 20
    changed = (img != raw).any(axis=2)
    assert 0.01 < changed.mean() < 0.5
    # the picture is drawn on the right frame: away from drawings it is that video frame
    assert np.abs(img[400:560, 300:500].astype(int) - raw[400:560, 300:500]).max() == 0


def test_bad_input_exits_nonzero_with_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("1,-1,10,20,30,40,0.9\n2,-1,10,20,30,40,0.8\n3,-1,10,20,-5,40,0.7\n")
    out = tmp_path / "o.png"
    proc = utrack("show", "--detections", bad, "--size", 50, 50, "--output", out)
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"utrack show: error: {bad}:3: box width and height")
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "status", "message"),
    [
        (["--detections", "{tmp}/missing.txt", "--output", "{tmp}/o.png"], 1,
         "--detections {tmp}/missing.txt: no such file"),
        (["--output", "{tmp}/o.png"], 2, "nothing to draw"),
        (["--detections", "{good}"], 2, "give --output"),
        (["--detections", "{good}", "--frames", "1:3", "--output", "{tmp}/o.png"], 2,
         "one .png but --frames selects 3 frames"),
        (["--detections", "{good}", "--frames", "3:1", "--output", "{tmp}/o.png"], 2,
         "before the first"),
        (["--detections", "{good}", "--frames", "x", "--output", "{tmp}/o.png"], 2,
         "--frames takes MOT frame numbers"),
        (["--detections", "{good}", "--output", "{tmp}/o.jpg"], 2, "unsupported ending"),
        (["--detections", "{good}", "--gt", "{good}", "--plot", "{tmp}/p.png"], 1,
         "good.txt:1:"),  # a det.txt is not a gt.txt
        (["--detections", "{good}", "--gt", "{gt}", "--plot", "{tmp}/p.png"], 1,
         "has no covariances"),
        (["--detections", "{good}", "--video", "{tmp}/none.avi", "--output", "{tmp}/o.png"],
         1, "no such file"),
        (["--detections", "{good}", "--size", "50", "50", "--frames", "0:2", "--output",
          "{tmp}/d"], 2, "frames count from 1"),
        (["--detections", "{good}", "--trails", "-1", "--output", "{tmp}/o.png"], 2,
         "--trails must be >= 0"),
    ],
)
def test_bad_arguments(tmp_path: Path, args: list[str], status: int, message: str) -> None:
    import contextlib
    import io

    good = tmp_path / "good.txt"
    good.write_text("1,-1,10,20,30,40,0.9\n")
    gt = tmp_path / "gt.txt"
    gt.write_text("1,1,10,20,30,40,1,1,1\n")
    argv = ["show", *(a.format(tmp=tmp_path, good=good, gt=gt) for a in args)]
    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        code = main(argv)
    err = buf.getvalue()
    assert code == status
    assert err.count("\n") == 1 and err.startswith("utrack show: error:"), err
    assert message.format(tmp=tmp_path) in err
    assert not (tmp_path / "o.png").exists() and not (tmp_path / "p.png").exists()


def test_real_video_frame_offset_and_range(tmp_path: Path, pets: dict[str, Path]) -> None:
    pytest.importorskip("cv2", reason="reading vtest.avi needs OpenCV")
    import contextlib
    import io

    from utrack_core.viz import VideoFrames

    out = tmp_path / "f.png"
    assert main(["show", "--video", str(pets["video"]), "--gt", str(pets["gt"]), "--frames",
                 "3", "--frame-offset", "2", "--no-legend", "--quiet", "--output",
                 str(out)]) == 0
    with VideoFrames(pets["video"]) as video:
        raw = video.read(4)  # file frame 3 - 1 + 2
    assert np.array_equal(load(out)[400:560, 300:500], raw[400:560, 300:500])
    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        code = main(["show", "--video", str(pets["video"]), "--gt", str(pets["gt"]),
                     "--frames", "900", "--output", str(tmp_path / "g.png")])
    assert code == 1
    assert "frame 900 is video" in buf.getvalue() and "indices 0..794" in buf.getvalue()


def test_raw_scores_need_the_scores_option(tmp_path: Path) -> None:
    import contextlib
    import io

    raw = tmp_path / "det.txt"
    raw.write_text("1,-1,10,20,30,40,12.5,-1,-1,-1\n1,-1,60,20,30,40,-2.5,-1,-1,-1\n")
    out = tmp_path / "o.png"
    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        assert main(["show", "--detections", str(raw), "--output", str(out)]) == 1
    assert "score must lie in [0, 1]" in buf.getvalue() and not out.exists()
    assert main(["show", "--detections", str(raw), "--scores", "rescale", "--quiet",
                 "--output", str(out)]) == 0
    assert load(out).shape == (60 + 16, 90 + 16, 3)

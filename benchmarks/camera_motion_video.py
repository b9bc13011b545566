"""``utrack camera-motion`` on a synthetic moving-camera clip cut from PETS09 (issue #27).

  python benchmarks/camera_motion_video.py [--data ../shared/data] [--output DIR]

The PETS09-S2L1 video (``opencv-samples/vtest.avi``, a still camera) is seen through a
480x360 window that shakes sinusoidally (up to 19 px/frame horizontally, 8 vertically)
for 200 frames; its ground truth and SORT's Faster R-CNN detections are moved into the
window (boxes whose centre leaves it are dropped, the others clipped). ByteTrack tracks
the detections with no camera motion, with the true warps, and with the warps
``utrack camera-motion`` estimates from the clip (detections masked); TrackEval scores
each (MOT15 rules). Nothing is random or tuned.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from utrack_core.camera_motion import warp_boxes
from utrack_core.cli import main
from utrack_core.io.gmc import read_gmc, write_gmc

FRAMES, WIDTH, HEIGHT = 200, 480, 360


def window(t: int) -> np.ndarray:
    """Source pixels to frame-t pixels of the shaking window."""
    ox = 140 + 120 * np.sin(2 * np.pi * t / 40)
    oy = 100 + 80 * np.sin(2 * np.pi * t / 60 + 1)
    return np.array([[1.0, 0.0, -ox], [0.0, 1.0, -oy]])


def _move_rows(src: Path, out: Path, windows: list[np.ndarray]) -> None:
    rows = np.loadtxt(src, delimiter=",")
    kept = []
    for r in rows[rows[:, 0] <= FRAMES]:
        t = int(r[0]) - 1
        b = warp_boxes(np.array([[r[2], r[3], r[2] + r[4], r[3] + r[5]]]), windows[t])[0]
        cx, cy = (b[:2] + b[2:]) / 2
        if 0 <= cx < WIDTH and 0 <= cy < HEIGHT:
            b = np.clip(b, 0, [WIDTH, HEIGHT, WIDTH, HEIGHT])
            kept.append([*r[:2], b[0], b[1], b[2] - b[0], b[3] - b[1], *r[6:]])
    fmt = ["%d", "%d", "%.2f", "%.2f", "%.2f", "%.2f"] + ["%g"] * (rows.shape[1] - 6)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(out, np.array(kept), fmt=fmt, delimiter=",")


def build(data: Path, root: Path) -> list[np.ndarray]:
    """Write the clip (image folder), its gt, detections and true GMC file under `root`."""
    import cv2

    windows = [window(t) for t in range(FRAMES)]
    seq = root / "gt" / "SYN"
    (seq / "img1").mkdir(parents=True, exist_ok=True)
    cap = cv2.VideoCapture(str(data / "opencv-samples" / "vtest.avi"))
    for t in range(FRAMES):
        ok, bgr = cap.read()
        assert ok, "vtest.avi is shorter than the clip"
        cv2.imwrite(str(seq / "img1" / f"{t + 1:06d}.png"),
                    cv2.warpAffine(bgr, windows[t], (WIDTH, HEIGHT)))
    cap.release()
    pets = data / "MOT15"
    _move_rows(pets / "train" / "PETS09-S2L1" / "gt" / "gt.txt", seq / "gt" / "gt.txt", windows)
    _move_rows(pets / "detections" / "sort_frcnn" / "PETS09-S2L1" / "det.txt",
               root / "dets" / "SYN.txt", windows)
    (seq / "seqinfo.ini").write_text(
        f"[Sequence]\nname=SYN\nimDir=img1\nframeRate=7\nseqLength={FRAMES}\n"
        f"imWidth={WIDTH}\nimHeight={HEIGHT}\nimExt=.png\n")
    true = [np.eye(2, 3)]
    for t in range(1, FRAMES):
        prev = np.vstack([cv2.invertAffineTransform(windows[t - 1]), [0, 0, 1]])
        true.append(np.vstack([windows[t], [0, 0, 1]])[:2] @ prev)
    (root / "true").mkdir(exist_ok=True)
    write_gmc(root / "true" / "GMC-SYN.txt", true)
    return true


def _centre_errors(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    c = np.array([WIDTH / 2, HEIGHT / 2])
    diff = np.einsum("nij,j->ni", est[:, :, :2] - true[:, :, :2], c) + est[:, :, 2] - true[:, :, 2]
    out: np.ndarray = np.linalg.norm(diff, axis=1)[1:]
    return out


def run(data: Path, root: Path) -> None:
    true = np.asarray(build(data, root))
    dets, seq = root / "dets" / "SYN.txt", root / "gt" / "SYN"
    assert main(["camera-motion", "--video", str(seq / "img1"), "--detections", str(dets),
                 "--scores", "rescale", "--output", str(root / "est" / "GMC-SYN.txt"),
                 "--overwrite", "--quiet"]) == 0
    e = _centre_errors(read_gmc(root / "est" / "GMC-SYN.txt"), true)
    print(f"estimated vs true warp at the centre: median {np.median(e):.3f} px, "
          f"95 % {np.percentile(e, 95):.3f} px, max {e.max():.3f} px")
    for mode in ("none", "true", "est"):
        cmc = [] if mode == "none" else ["--camera-motion", str(root / mode)]
        out = root / f"out_{mode}"
        assert main(["track", "--tracker", "bytetrack", "--detections", str(dets), "--seqinfo",
                     str(seq / "seqinfo.ini"), "--scores", "rescale", "--output",
                     str(out / "SYN.txt"), "--overwrite", "--quiet", *cmc]) == 0
        print(f"camera motion: {mode}")
        assert main(["eval", "--gt", str(root / "gt"), "--benchmark", "MOT15", "--sequences",
                     "SYN", "--results", str(out)]) == 0


def _cli() -> None:
    here = Path(__file__).resolve().parents[1]
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, default=here.parent / "shared" / "data")
    p.add_argument("--output", type=Path, help="keep the clip and results here")
    args = p.parse_args()
    if args.output is not None:
        run(args.data, args.output)
        return
    with tempfile.TemporaryDirectory() as tmp:
        run(args.data, Path(tmp))


if __name__ == "__main__":
    _cli()

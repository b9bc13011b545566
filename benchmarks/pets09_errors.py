"""Where a PETS09 detection file goes wrong: near-miss boxes and persistent false positives.

    .venv/bin/python benchmarks/pets09_errors.py DETECTIONS [SCORE_THRESHOLD]

For the detections with score >= SCORE_THRESHOLD (default 0.1), matched one-to-one to the
MOT15 PETS09-S2L1 gt at IoU >= 0.5 (``benchmarks/train_pets09.py``'s matching): how many gt
boxes are missed, how many of those have a detection at IoU 0.3-0.5 (box placement), and
the 20-px cells where unmatched detections recur in the most frames (a static object taken
for a person shows up as one cell in nearly every frame).
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import train_pets09


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    return inter / (area_a[:, None] + area_b[None, :] - inter)


def main(argv: list[str]) -> int:
    from utrack_core.eval import match_boxes_by_iou
    from utrack_core.io import read_detections

    pairs = list(read_detections(argv[0]))
    threshold = float(argv[1]) if len(argv) > 1 else 0.1
    frames = [f for f, _ in pairs]
    gt, ignore = train_pets09.ground_truth(range(frames[0], frames[-1] + 1))
    missed = near = 0
    cells: Counter[tuple[int, ...]] = Counter()
    for frame, dets in pairs:
        boxes = dets.boxes[dets.scores >= threshold]
        g = gt[frame][~ignore[frame]]
        match = (
            match_boxes_by_iou(boxes, g, iou_threshold=0.5)
            if len(boxes) and len(g)
            else np.zeros((0, 2), dtype=int)
        )
        lost = np.setdiff1d(np.arange(len(g)), match[:, 1])
        missed += len(lost)
        if len(lost) and len(boxes):
            near += int((_iou(g[lost], boxes).max(axis=1) >= 0.3).sum())
        for box in boxes[np.setdiff1d(np.arange(len(boxes)), match[:, 0])]:
            cells[tuple(int(v) for v in box // 20)] += 1
    print(f"{argv[0]}: gt frames {frames[0]}..{frames[-1]}, score >= {threshold}")
    print(f"missed gt boxes {missed}, of which with a detection at IoU 0.3-0.5: {near}")
    print("unmatched detections, most frequent 20-px cells (x1, y1, x2, y2) and frames:")
    for cell, count in cells.most_common(3):
        print(f"  {cell}: {count} of {len(frames)} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

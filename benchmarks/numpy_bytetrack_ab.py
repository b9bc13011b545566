"""What the block Kalman kernels save on NumPy ByteTrack.

Plain ByteTrack on the NumPy kernels, on ``speed.py``'s seeded stream (N = 50 by default),
the per-frame ``Detections`` built inside the clock, in two variants run interleaved in
one process (variant 1, 2, 1, 2, ...; a fresh tracker each repeat, the first 20 frames
untimed, garbage collection off):

- ``reference KF``: the 8x8 reference kernels (``_fastkf``);
- ``block KF``: the block kernels (``_fastkf_block``, ByteTrack's default with fixed
  noise), what ``speed.py`` times.

Every variant's output is checked to be the same (ids, boxes, covariances) as the first's.
Per variant: median CPU (``thread_time``) and wall ms/frame, and the ratio to the first
paired per repeat (median, range).

  python benchmarks/numpy_bytetrack_ab.py [--n 50] [--repeats 15] [--solver auto]

``--solver numpy`` times what an installation with NumPy alone runs (no SciPy, no lap:
``solver="auto"`` then resolves to the pure-NumPy assignment solver).
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import environment, print_environment
from speed import make_stream

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig
from utrack_core.trackers import ByteTrack
from utrack_core.trackers._backend import kernels

VARIANTS = ("reference KF", "block KF")
WARMUP = 20


SOLVER = "auto"


def _tracker(variant: int) -> ByteTrack:
    t = ByteTrack(ByteTrackConfig(backend="numpy", solver=SOLVER))
    if variant == 0:
        t._k = kernels("numpy")  # the 8x8 reference kernel set
    return t


def _run(variant: int, stream: list, keep: bool) -> tuple[float, float, list]:
    t = _tracker(variant)
    for fr in stream[:WARMUP]:
        t.update(Detections(boxes=fr.boxes, scores=fr.scores))
    outs = []
    cpu, wall = time.thread_time(), time.perf_counter()
    for fr in stream[WARMUP:]:
        out = t.update(Detections(boxes=fr.boxes, scores=fr.scores))
        if keep:
            outs.append(out)
    cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
    frames = len(stream) - WARMUP
    return 1e3 * cpu / frames, 1e3 * wall / frames, outs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50, help="objects per frame")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--solver", default="auto", help="ByteTrackConfig.solver")
    args = parser.parse_args()
    global SOLVER
    SOLVER = args.solver
    print_environment(environment())
    print(f"# load average at start: {os.getloadavg()}")
    stream = make_stream(args.n, args.frames, 0)
    first = _run(0, stream, keep=True)[2]
    for v in range(1, len(VARIANTS)):  # same output, bit for bit
        for a, b in zip(first, _run(v, stream, keep=True)[2], strict=True):
            for name in ("ids", "boxes", "covariances", "detection_index"):
                if getattr(a, name).tobytes() != getattr(b, name).tobytes():
                    raise SystemExit(f"variant {VARIANTS[v]!r} differs in {name}")
    print("# outputs: identical (ids, boxes, covariances, detection rows) in all variants")
    gc.disable()
    cpu: list[list[float]] = [[] for _ in VARIANTS]
    wall: list[list[float]] = [[] for _ in VARIANTS]
    for _ in range(args.repeats):
        for v in range(len(VARIANTS)):
            c, w, _ = _run(v, stream, keep=False)
            cpu[v].append(c)
            wall[v].append(w)
    gc.enable()
    solver = _tracker(1)._solver
    print(f"N = {args.n}, {args.frames - WARMUP} timed frames, {args.repeats} repeats, "
          f"solver {solver}")
    print(f"{'variant':34s} {'cpu ms':>8s} {'wall ms':>8s}  cpu vs first (range)")
    for v, name in enumerate(VARIANTS):
        ratios = [c / c0 for c, c0 in zip(cpu[v], cpu[0], strict=True)]
        print(f"{name:34s} {statistics.median(cpu[v]):8.4f} {statistics.median(wall[v]):8.4f}"
              f"  {statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})")
    print(f"# load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()

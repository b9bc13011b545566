"""Soak test: a long stream through UncertaintyTrack-ByteTrack in one process.

Reports the time per frame over the run (in windows) and the peak memory, which must stay
flat: no growth with the number of frames or of finished tracks.

  python benchmarks/soak.py [--frames 100000] [--objects 100] [--tracker ut-bytetrack]

The stream is seeded: objects move with noise, appear and disappear (so tracks keep being
born and finished), with missed and low-score detections and box covariances.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import environment, print_environment, save_json, table

from utrack_core import Detections
from utrack_core.io.runner import build_tracker, tracker_config


def stream(n_frames: int, n_objects: int, seed: int):
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0], [1920, 1080], size=(n_objects, 2))
    vel = rng.normal(0, 2, size=(n_objects, 2))
    size = rng.uniform([20, 50], [80, 200], size=(n_objects, 2))
    for _ in range(n_frames):
        pos += vel
        out = (pos[:, 0] < -100) | (pos[:, 0] > 2020) | (pos[:, 1] < -100) | (pos[:, 1] > 1180)
        renew = out | (rng.random(n_objects) < 0.002)  # objects leave and new ones enter
        k = int(renew.sum())
        if k:
            pos[renew] = rng.uniform([0, 0], [1920, 1080], size=(k, 2))
            vel[renew] = rng.normal(0, 2, size=(k, 2))
        seen = rng.random(n_objects) > 0.1
        xy = pos[seen] + rng.normal(0, 1.5, size=(int(seen.sum()), 2))
        wh = size[seen]
        boxes = np.column_stack([xy, xy + wh])
        scores = np.clip(rng.normal(0.75, 0.2, len(boxes)), 0.05, 1.0)
        sd = np.column_stack([wh, wh]) * 0.03
        covs = np.einsum("ni,ij->nij", sd**2, np.eye(4))
        yield Detections(boxes=boxes, scores=scores, covariances=covs)


def _rss_mib() -> float:
    """Resident memory of this process (Linux /proc; NaN elsewhere)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--objects", type=int, default=100)
    p.add_argument("--tracker", default="ut-bytetrack")
    p.add_argument("--windows", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/soak.json"))
    args = p.parse_args(argv)
    env = environment()
    print_environment(env)
    print(
        f"# tracker {args.tracker}, {args.frames} frames, {args.objects} objects, seed {args.seed}"
    )
    tracker = build_tracker(tracker_config(args.tracker))
    window = max(args.frames // args.windows, 1)
    rows = []
    t_update = 0.0
    max_id = 0
    start = time.perf_counter()
    for i, dets in enumerate(stream(args.frames, args.objects, args.seed), start=1):
        t0 = time.perf_counter()
        out = tracker.update(dets)
        t_update += time.perf_counter() - t0
        if len(out):
            max_id = max(max_id, int(out.ids.max()))
        if i % window == 0:
            rows.append(
                [
                    i,
                    1000 * t_update / window,
                    tracker.num_tracks,
                    max_id,
                    _rss_mib(),
                    resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                ]
            )
            t_update = 0.0
            print(
                f"  frame {i:7d}: {rows[-1][1]:.3f} ms/frame, live tracks {tracker.num_tracks}, "
                f"ids so far {max_id}, RSS {rows[-1][4]:.1f} MiB (peak {rows[-1][5]:.1f})",
                flush=True,
            )
    total = time.perf_counter() - start
    header = ["frames", "ms/frame (update)", "live tracks", "ids issued", "RSS MiB", "peak RSS MiB"]
    print("\n" + table(header, rows))
    first, last = rows[0], rows[-1]
    verdict = {
        "time_growth": last[1] / first[1],
        "memory_growth_mib": last[4] - first[4],
        "flat": last[4] - first[4] < 5.0 and last[1] / first[1] < 1.5,
    }
    print(
        f"\ntotal {total:.0f} s; last/first window time ratio {verdict['time_growth']:.2f}, "
        f"RSS change {verdict['memory_growth_mib']:+.2f} MiB -> flat: {verdict['flat']}"
    )
    save_json(
        args.output,
        {
            "environment": env,
            "args": vars(args),
            "header": header,
            "rows": rows,
            "verdict": verdict,
        },
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Our ByteTrack at two revisions of the code, side by side: speed and identical output.

Times ``ByteTrack`` (default settings, NumPy kernels unless ``--backend``) at the working
tree's code ("new") and at a git revision's ("base", exported with ``git archive REV src``
into a temporary folder), in alternating fresh processes (base, new, base, new, ...), on

- ``mot17``: the real YOLOX-X detections of the seven MOT17 half-val sequences in
  ``../shared/data/MOT17/detections/yolox_x_ablation`` (5316 frames, ~36 detections a
  frame; skipped with a message when absent), and
- ``stream``: ``speed.py``'s seeded synthetic stream (N objects, 300 frames, seed 0).

Each process reads its input first, then runs the whole input three times and reports its
best ms/frame (``update()`` and, on the stream, building ``Detections`` inside the clock),
and a digest of every frame's output (ids, boxes, detection rows, covariances). The table
gives the minimum over the rounds per revision, their ratio, and whether the digests agree.
Run from the repository root::

    python benchmarks/revision_ab.py --base eb2f6d4 [--rounds 4] [--solver numpy scipy]
        [--data mot17 stream] [--n 50] [--backend numpy]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import REPO, SHARED, environment, print_environment

MOT17_DETS = SHARED / "data" / "MOT17" / "detections" / "yolox_x_ablation"


def _child(data: str, solver: str, backend: str, n: int) -> None:
    """Run in a fresh process whose ``utrack_core`` is one revision's; print one JSON line."""
    from utrack_core import Detections
    from utrack_core.config import ByteTrackConfig
    from utrack_core.trackers import ByteTrack

    if data == "mot17":
        from utrack_core.io.mot import read_mot_detections

        files = sorted(MOT17_DETS.glob("*.txt"))
        seqs = [[d for _, d in read_mot_detections(f)] for f in files]
        build = None
    else:
        from speed import make_stream

        stream = make_stream(n, 300, 0)
        seqs = [[(fr.boxes, fr.scores) for fr in stream]]
        build = Detections
    frames = sum(len(s) for s in seqs)
    digest = hashlib.sha256()
    best = float("inf")
    for rep in range(3):
        total = 0.0
        for seq in seqs:
            t = ByteTrack(ByteTrackConfig(backend=backend, solver=solver))
            outs = []
            start = time.perf_counter()
            for item in seq:
                d = item if build is None else build(boxes=item[0], scores=item[1])
                outs.append(t.update(d))
            total += time.perf_counter() - start
            if rep == 0:
                for o in outs:
                    for a in (o.ids, o.boxes, o.detection_index, o.covariances):
                        digest.update(a.tobytes())
        best = min(best, 1e3 * total / frames)
    print(json.dumps({"ms": best, "digest": digest.hexdigest()[:16], "frames": frames}))


def _export(rev: str, into: Path) -> Path:
    archive = into / "src.tar"
    with archive.open("wb") as fh:
        subprocess.run(["git", "-C", str(REPO), "archive", rev, "src"], stdout=fh, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", help="git revision to compare the working tree with")
    parser.add_argument("--rounds", type=int, default=4, help="alternating process pairs")
    parser.add_argument("--solver", nargs="+", default=["numpy", "scipy"])
    parser.add_argument("--data", nargs="+", default=["mot17", "stream"],
                        choices=["mot17", "stream"])
    parser.add_argument("--n", type=int, default=50, help="objects per frame of the stream")
    parser.add_argument("--backend", default="numpy", choices=["numpy", "numba"])
    parser.add_argument("--child", nargs=2, metavar=("DATA", "SOLVER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child[0], args.child[1], args.backend, args.n)
        return
    if not args.base:
        parser.error("--base REV is required")
    print_environment(environment())
    print(f"# base: {args.base} (git archive), new: the working tree; load at start "
          f"{os.getloadavg()[0]:.2f}")
    data = list(args.data)
    if "mot17" in data and not MOT17_DETS.is_dir():
        print(f"skipped: mot17 ({MOT17_DETS} is absent)")
        data.remove("mot17")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"base": _export(args.base, Path(tmp)), "new": REPO / "src"}
        rows = []
        for d in data:
            for solver in args.solver:
                got: dict[str, list[dict]] = {"base": [], "new": []}
                for _ in range(args.rounds):
                    for name, src in trees.items():
                        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
                            [str(src), str(REPO / "benchmarks")]))
                        out = subprocess.run(
                            [sys.executable, __file__, "--child", d, solver,
                             "--backend", args.backend, "--n", str(args.n)],
                            env=env, capture_output=True, text=True, check=True,
                        ).stdout.strip().splitlines()[-1]
                        got[name].append(json.loads(out))
                b = min(r["ms"] for r in got["base"])
                n_ = min(r["ms"] for r in got["new"])
                same = {r["digest"] for r in got["base"]} == {r["digest"] for r in got["new"]}
                label = d if d == "mot17" else f"stream N={args.n}"
                rows.append((label, solver, got["new"][0]["frames"], b, n_, same))
    print(f"\nByteTrack, {args.backend} kernels; best of 3 runs per process, minimum over "
          f"{args.rounds} processes per revision")
    print(f"{'data':14s} {'solver':7s} {'frames':>6s} {'base ms':>8s} {'new ms':>8s} "
          f"{'new/base':>8s}  output")
    for label, solver, frames, b, n_, same in rows:
        print(f"{label:14s} {solver:7s} {frames:6d} {b:8.4f} {n_:8.4f} {n_ / b:8.3f}  "
              f"{'identical' if same else 'DIFFERENT'}")
    print(f"# load at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

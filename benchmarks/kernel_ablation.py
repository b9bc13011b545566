"""What each numba kernel buys: CPU ms/frame with one kernel swapped for its NumPy twin.

Run from the repository root (numba installed)::

    python benchmarks/kernel_ablation.py                 # N = 50, 300 frames, 5 repeats
    python benchmarks/kernel_ablation.py --n 200 --repeats 3
    python benchmarks/kernel_ablation.py --part block --repeats 9   # needs roboflow trackers

For every tracker of ``benchmarks/speed.py`` (ByteTrack, UT-ByteTrack paper and calibrated,
OC-SORT, UT-OC-SORT) on the numba back-end, and for every kernel of
``utrack_core.trackers._backend.Kernels``, the tracker runs the seeded stream of
``speed.make_stream`` with that one kernel replaced by the NumPy one (all cases of a repeat
interleaved, garbage collection off, the first 20 frames untimed) and the best CPU
ms/frame over the repeats is printed next to the all-numba and the all-NumPy runs. A
kernel whose swap costs no more than the noise does not pay for its lines (issue #28);
docs/speed.md keeps the table this printed.

``--part block``: NumPy ByteTrack with and without the block Kalman kernels
(``kalman.predict_xyah_blocks``/``update_rows_blocks``) against roboflow ``trackers``'
ByteTrack, the three interleaved per repeat; the median of the paired ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import speed

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import (
    OCSORT,
    ByteTrack,
    _backend,
)

WARMUP = 20


def _trackers() -> dict[str, tuple[Callable[[str], Any], bool]]:
    """Name -> (build a tracker on a back-end, whether it takes covariances)."""
    rep = dataclasses.replace
    return {
        "ByteTrack": (lambda b: ByteTrack(ByteTrackConfig(backend=b)), False),  # type: ignore[arg-type]
        "UT-ByteTrack": (lambda b: ByteTrack(rep(uncertaintytrack("bytetrack"), backend=b)), True),
        "UT-ByteTrack-cal": (
            lambda b: ByteTrack(rep(uncertaintytrack("bytetrack", variant="calibrated"), backend=b)),
            True,
        ),
        "OC-SORT": (lambda b: OCSORT(OCSORTConfig(backend=b)), False),  # type: ignore[arg-type]
        "UT-OC-SORT": (lambda b: OCSORT(rep(uncertaintytrack("ocsort"), backend=b)), True),
    }


def _run(make: Callable[[], Any], frames: list[Any], covs: bool) -> float:
    """CPU ms per timed frame of one fresh tracker over `frames`."""
    tracker = make()
    total = 0.0
    gc.collect()
    gc.disable()
    try:
        for i, fr in enumerate(frames):
            c0 = time.thread_time()
            d = Detections(boxes=fr.boxes, scores=fr.scores,
                           covariances=fr.covariances if covs else None)
            tracker.update(d)
            if i >= WARMUP:
                total += time.thread_time() - c0
    finally:
        gc.enable()
    return 1e3 * total / max(1, len(frames) - WARMUP)


def _block_part(frames: list[Any], repeats: int) -> int:
    """Peer / NumPy ByteTrack with and without the block Kalman kernels (paired repeats)."""
    try:
        import supervision as sv
        import trackers
    except Exception as exc:  # ImportError or a broken install
        print(f"skipped: roboflow trackers not importable ({type(exc).__name__}: {exc})")
        return 2
    plain = _backend.kernels("numpy")

    def ours(block: bool) -> Callable[[], Any]:
        def make() -> Any:
            t = ByteTrack(ByteTrackConfig(backend="numpy"))
            if not block:
                t._k = plain
            return t
        return make

    class _Peer:  # the peer with speed.py's input conversion inside the clock
        def __init__(self) -> None:
            self.t = trackers.ByteTrackTracker()

        def update(self, d: Detections) -> Any:
            return self.t.update(sv.Detections(
                xyxy=d.boxes.astype(np.float32), confidence=d.scores.astype(np.float32),
                class_id=np.zeros(len(d.boxes), dtype=int)))

    cases = {"peer": _Peer, "block": ours(True), "no block": ours(False)}
    ms: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeats):
        for name, make in cases.items():
            ms[name].append(_run(make, frames, False))
    for name, v in ms.items():
        print(f"{name:9s} CPU ms/frame median {np.median(v):.3f} (min {min(v):.3f})")
    for name in ("block", "no block"):
        r = [p / o for p, o in zip(ms["peer"], ms[name], strict=True)]
        print(f"peer / NumPy ByteTrack, {name}: {np.median(r):.2f}x (repeats {min(r):.2f}-{max(r):.2f}x)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--part", choices=("kernels", "block"), default="kernels")
    args = ap.parse_args(argv)
    print("command: python " + " ".join([sys.argv[0], *(argv or sys.argv[1:])]))
    import numba

    print(f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
          f"seed {args.seed}, N = {args.n}, {args.frames} frames, best of {args.repeats}")
    frames = speed.make_stream(args.n, args.frames, args.seed)
    if args.part == "block":
        return _block_part(frames, args.repeats)
    fast, slow = _backend.kernels("numba"), _backend.kernels("numpy")
    names = [f.name for f in dataclasses.fields(fast) if f.name != "name"]
    variants: dict[str, str | None] = {"all numba": None, "all numpy": "*", **{k: k for k in names}}
    rows: dict[tuple[str, str], float] = {}
    for rep in range(args.repeats):
        for tname, (build, covs) in _trackers().items():
            for vname, swap in variants.items():
                def make(build: Callable[[str], Any] = build, swap: str | None = swap) -> Any:
                    if swap == "*":
                        return build("numpy")
                    t = build("numba")
                    if swap is not None:
                        t._k = dataclasses.replace(t._k, **{swap: getattr(slow, swap)})
                    return t

                ms = _run(make, frames, covs)
                key = (tname, vname)
                rows[key] = min(rows.get(key, np.inf), ms)
        print(f"  repeat {rep + 1}/{args.repeats} done", flush=True)
    tnames = list(_trackers())
    print("\nCPU ms/frame (best of repeats); swap rows: +% over all numba")
    print(f"{'':20s}" + "".join(f"{t:>18s}" for t in tnames))
    for vname in variants:
        cells = []
        for t in tnames:
            ms, base = rows[(t, vname)], rows[(t, "all numba")]
            cells.append(f"{ms:8.3f}" + (f" ({100 * (ms / base - 1):+5.0f}%)" if vname != "all numba" else " " * 9))
        print(f"{vname:20s}" + "".join(f"{c:>18s}" for c in cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

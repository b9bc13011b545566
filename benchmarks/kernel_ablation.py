"""What each numba kernel buys: CPU ms/frame with one kernel swapped for its NumPy twin.

Run from the repository root (numba installed)::

    python benchmarks/kernel_ablation.py                 # N = 50, 300 frames, 5 repeats
    python benchmarks/kernel_ablation.py --n 200 --repeats 3

For every tracker of ``benchmarks/speed.py`` (ByteTrack, UT-ByteTrack paper and calibrated,
OC-SORT, UT-OC-SORT) on the numba back-end, and for every kernel of
``utrack_core.trackers._backend.Kernels``, the tracker runs the seeded stream of
``speed.make_stream`` with that one kernel replaced by the NumPy one (all cases of a repeat
interleaved, garbage collection off, the first 20 frames untimed) and the best CPU
ms/frame over the repeats is printed next to the all-numba and the all-NumPy runs. A
kernel whose swap costs no more than the noise does not pay for its lines (issue #28);
docs/speed.md keeps the table this printed.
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


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("command: python " + " ".join([sys.argv[0], *(argv or sys.argv[1:])]))
    import numba

    print(f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
          f"seed {args.seed}, N = {args.n}, {args.frames} frames, best of {args.repeats}")
    frames = speed.make_stream(args.n, args.frames, args.seed)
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

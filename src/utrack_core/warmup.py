"""Compile the numba kernels into numba's on-disk cache ahead of use.

``python -m utrack_core.warmup`` (or ``utrack warmup``) runs every tracker variant with
``backend="numba"`` on a small synthetic stream, so that each kernel is compiled for the
array layouts the trackers pass it, and then writes the stamp that tells
``backend="auto"`` the cache is warm (:mod:`utrack_core.trackers._warm`). A process whose
``backend="auto"`` tracker finds the cache cold starts this in the background by itself
(``--background``: low priority, no output); running it in the foreground once after
installing (or in a container build) avoids even that. Needs the optional ``numba``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

__all__ = ["main", "warm_up"]


def _stream(
    frames: int, seed: int, n: int = 12
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Boxes (K, 4), scores (K,), covariances (K, 4, 4) of `n` objects that drift and vanish."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 600.0, (n, 2))
    wh = rng.uniform(20.0, 60.0, (n, 2)) * [1.0, 2.0]
    vel = rng.normal(0.0, 2.0, (n, 2))
    for f in range(frames):
        xy += vel
        seen = rng.random(n) > 0.15
        if f % 9 == 8:
            seen[:] = False  # an empty frame
        boxes = np.concatenate([xy, xy + wh], axis=1)[seen]
        boxes += rng.normal(0.0, 0.5, boxes.shape)
        k = len(boxes)
        scores = np.where(rng.random(k) < 0.7, rng.uniform(0.6, 0.95, k), rng.uniform(0.15, 0.6, k))
        a = rng.normal(0.0, 1.0, (k, 4, 4)) * np.sqrt(wh[seen].mean(axis=1))[:, None, None] * 0.1
        covs = a @ a.swapaxes(1, 2) + np.eye(4) * rng.uniform(0.5, 30.0, (k, 1, 1))
        yield boxes, scores, 0.5 * (covs + covs.swapaxes(1, 2))


def _configs() -> list[object]:
    from .config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
    from .presets import uncertaintytrack

    out: list[object] = []
    for base, ut, tracker in ((ByteTrackConfig(), uncertaintytrack("bytetrack"), "bytetrack"),
                              (OCSORTConfig(), uncertaintytrack("ocsort"), "ocsort")):
        variants = [
            base,
            ut,
            uncertaintytrack(tracker, variant="calibrated"),  # type: ignore[call-overload]
            dataclasses.replace(ut, class_aware=True, uncertainty=dataclasses.replace(
                ut.uncertainty, mahalanobis_gate=9.49, measurement_noise="released",
                ellipse_rule="released", births_from_relaxed_boxes=True)),
            dataclasses.replace(base, uncertainty=UncertaintyConfig(
                ellipse_filter=True, ellipse_rule="axis_aligned", relaxation=True,
                greedy_matching=False)),
        ]
        out += [dataclasses.replace(c, backend="numba") for c in variants]
    return out


def warm_up(frames: int = 30) -> float:
    """Run every tracker variant with the numba kernels; return the seconds it took.

    Raises
    ------
    ImportError
        When numba is not installed.
    """
    from .config import ByteTrackConfig
    from .detections import Detections
    from .trackers import OCSORT, ByteTrack

    t0 = time.perf_counter()
    # 12 objects, then 1 and 2: a store of one row hands the kernels C-contiguous views
    # where larger ones give strided views, and each layout compiles its own version.
    streams = [list(_stream(frames, 0)), list(_stream(12, 1, n=1)), list(_stream(12, 2, n=2))]
    for config in _configs():
        for with_cov, data in ((True, streams[0]), (False, streams[0]), (True, streams[1]),
                               (False, streams[1]), (True, streams[2])):
            tracker = (ByteTrack if isinstance(config, ByteTrackConfig) else OCSORT)(
                config  # type: ignore[arg-type]
            )
            for i, (boxes, scores, covs) in enumerate(data):
                labels = np.arange(len(boxes)) % 2
                dets = Detections(boxes=boxes, scores=scores, labels=labels,
                                  covariances=covs if with_cov else None)
                tracker.update(dets, frame_gap=2 if i == 5 else 1)
    return time.perf_counter() - t0


def _write_stamp(stamp: Path, seconds: float) -> None:
    from .io.atomic import atomic_write

    with atomic_write(stamp) as fh:
        fh.write(f"numba kernels compiled in {seconds:.1f} s\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m utrack_core.warmup``."""
    parser = argparse.ArgumentParser(prog="python -m utrack_core.warmup",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--background", action="store_true",
                        help="low priority, no output (how backend='auto' starts it)")
    parser.add_argument("--stamp", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--lock", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    from .trackers import _warm

    stamp = args.stamp or _warm.stamp_path()
    try:
        if args.background:
            with contextlib.suppress(OSError, AttributeError):
                os.nice(10)
        seconds = warm_up()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        _write_stamp(stamp, seconds)
    except Exception as exc:  # reported, never raised into a user's process
        if not args.background:
            print(f"warm-up failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    finally:
        if args.lock is not None:
            args.lock.unlink(missing_ok=True)
    if not args.background:
        print(f"numba kernels compiled and cached in {seconds:.1f} s ({stamp.parent})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

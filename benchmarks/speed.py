"""Per-frame speed of our trackers and of their peers on one seeded synthetic stream.

Run from the repository root::

    python benchmarks/speed.py                      # full run (N = 10 50 200 500 1000)
    python benchmarks/speed.py --quick              # smoke run: small N, few frames
    python benchmarks/speed.py --output out.json    # results as JSON, plus a CSV beside it

The script installs nothing. Peers (roboflow ``trackers``, ``boxmot`` Python and C++
backends, ``norfair``) are timed when they are importable in the running interpreter and
skipped with a printed ``skipped:`` line naming the reason otherwise; docs/speed.md says how to install them in a
separate environment. Every tracker sees the identical stream (same boxes and scores per
frame, same order); only ``update()`` is timed, warm-up frames are excluded, each case is
repeated (repeats of all cases interleaved) and the median is reported. The clock covers
what a user's loop does per frame: building the library's input container from the
frame's arrays (our ``Detections``, with covariances for the UncertaintyTrack variants:
``UT-*`` the paper presets, ``UT-ByteTrack-cal`` the calibrated variant;
supervision's ``Detections``; norfair's ``Detection`` list) and ``update()``. The cost of
our ``Detections`` alone is reported too, as is a fresh process's cold start.

Stream (seed ``--seed``): N objects with pedestrian-like boxes (w 20-80 px, h 1.5-3 w)
moving with constant velocity plus a random-walk acceleration in a scene whose area grows
with N (1920x1080 px at N = 50, so the density stays that of a busy MOT17 sequence);
each object is missed with probability 0.1, has a high score (0.6-0.95) with probability
0.75 and a low one (0.15-0.6) otherwise, corner noise of 2 % of its size, and 5 % of the
detections carry a 15x larger covariance; Poisson(0.1 N) false positives per frame with
scores 0.1-0.7; every 50th frame has no detection at all. Detection order is shuffled.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime as _dt
import gc
import importlib
import importlib.metadata
import io
import json
import logging
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUTPUT = REPO / "benchmarks" / "results" / "speed.json"
FULL_NS = (10, 50, 200, 500, 1000)
QUICK_NS = (10, 50)
#: Name of each stage function of our trackers, as wrapped by the per-stage profile.


# --------------------------------------------------------------------------- stream
@dataclass(frozen=True)
class Frame:
    """One frame of the stream: xyxy boxes (K, 4), scores (K,), covariances (K, 4, 4)."""

    boxes: np.ndarray
    scores: np.ndarray
    covariances: np.ndarray


def make_stream(n: int, frames: int, seed: int) -> list[Frame]:
    """The seeded synthetic stream described in the module docstring."""
    rng = np.random.default_rng([seed, n])
    scale = math.sqrt(n / 50.0)
    width, height = 1920.0 * scale, 1080.0 * scale
    w = rng.uniform(20.0, 80.0, n)
    h = w * rng.uniform(1.5, 3.0, n)
    cx = rng.uniform(0.0, width, n)
    cy = rng.uniform(0.0, height, n)
    vx = rng.normal(0.0, 3.0, n)
    vy = rng.normal(0.0, 1.5, n)
    size = np.stack([w, h, w, h], axis=1)
    out = []
    for f in range(frames):
        vx += rng.normal(0.0, 0.2, n)
        vy += rng.normal(0.0, 0.1, n)
        cx += vx
        cy += vy
        for pos, vel, limit in ((cx, vx, width), (cy, vy, height)):
            low, high = pos < 0.0, pos > limit
            vel[low | high] *= -1.0
            pos[low] = -pos[low]
            pos[high] = 2.0 * limit - pos[high]
        seen = rng.random(n) > 0.1
        k = int(seen.sum())
        sigma = 0.02 * size[seen]
        boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)[seen]
        boxes = boxes + rng.normal(size=boxes.shape) * sigma
        sigma[rng.random(k) < 0.05] *= 15.0
        high_score = rng.random(k) < 0.75
        scores = np.where(high_score, rng.uniform(0.6, 0.95, k), rng.uniform(0.15, 0.6, k))
        nf = int(rng.poisson(0.1 * n))
        fw = rng.uniform(20.0, 80.0, nf)
        fh = fw * rng.uniform(1.5, 3.0, nf)
        fx = rng.uniform(0.0, width, nf)
        fy = rng.uniform(0.0, height, nf)
        fp = np.stack([fx - fw / 2, fy - fh / 2, fx + fw / 2, fy + fh / 2], axis=1)
        all_boxes = np.concatenate([boxes, fp])
        all_scores = np.concatenate([scores, rng.uniform(0.1, 0.7, nf)])
        all_sigma = np.concatenate([sigma, 0.1 * np.stack([fw, fh, fw, fh], axis=1)])
        perm = rng.permutation(len(all_boxes))
        all_boxes, all_scores, all_sigma = all_boxes[perm], all_scores[perm], all_sigma[perm]
        # y1 <= y2 and x1 <= x2 after noise: the boxes are >= 20 px and the noise 2 %.
        covs = np.zeros((len(all_boxes), 4, 4))
        covs[:, range(4), range(4)] = all_sigma**2
        if f % 50 == 49:
            all_boxes, all_scores, covs = all_boxes[:0], all_scores[:0], covs[:0]
        out.append(Frame(all_boxes, all_scores, covs))
    return out


# --------------------------------------------------------------------------- adapters
@dataclass
class Case:
    """A tracker to time: how to build it, its per-frame input, and one update."""

    name: str
    family: str  # "bytetrack", "ocsort" or "other"
    ours: bool
    make: Callable[[], Any]
    prepare: Callable[[Frame], Any]
    step: Callable[[Any, Any], Any]
    version: str = ""


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def our_backends() -> list[str]:
    """Kernel backends to time: numba (when installed) and NumPy."""
    from utrack_core.trackers._backend import _numba_available

    return (["numba"] if _numba_available() else []) + ["numpy"]


def our_cases() -> list[Case]:
    """Our four trackers on every available kernel backend, e.g. ``utrack ByteTrack [numba]``."""
    from dataclasses import replace

    from utrack_core import Detections
    from utrack_core.config import ByteTrackConfig, OCSORTConfig
    from utrack_core.presets import uncertaintytrack
    from utrack_core.trackers import OCSORT, ByteTrack

    def plain(fr: Frame) -> Any:
        return Detections(boxes=fr.boxes, scores=fr.scores)

    def with_cov(fr: Frame) -> Any:
        return Detections(boxes=fr.boxes, scores=fr.scores, covariances=fr.covariances)

    def step(t: Any, d: Any) -> Any:
        return t.update(d)

    v = _version("utrack-core")
    cases = []
    for b in our_backends():
        bt = ByteTrackConfig(backend=b)
        oc = OCSORTConfig(backend=b)
        ut_bt = replace(uncertaintytrack("bytetrack"), backend=b)
        cal_bt = replace(uncertaintytrack("bytetrack", variant="calibrated"), backend=b)
        ut_oc = replace(uncertaintytrack("ocsort"), backend=b)
        cases += [
            Case(f"utrack ByteTrack [{b}]", "bytetrack", True, lambda c=bt: ByteTrack(c), plain,
                 step, v),
            Case(f"utrack UT-ByteTrack [{b}]", "bytetrack", True, lambda c=ut_bt: ByteTrack(c),
                 with_cov, step, v),
            Case(f"utrack UT-ByteTrack-cal [{b}]", "bytetrack", True,
                 lambda c=cal_bt: ByteTrack(c), with_cov, step, v),
            Case(f"utrack OC-SORT [{b}]", "ocsort", True, lambda c=oc: OCSORT(c), plain, step, v),
            Case(f"utrack UT-OC-SORT [{b}]", "ocsort", True, lambda c=ut_oc: OCSORT(c),
                 with_cov, step, v),
        ]
        if b == "numpy":
            # What `pip install utrack-core` (NumPy alone) runs: no SciPy, no lap, so
            # solver="auto" resolves to the pure-NumPy assignment solver.
            np_only = ByteTrackConfig(backend=b, solver="numpy")
            cases.append(Case("utrack ByteTrack [numpy, NumPy-only solver]", "bytetrack", True,
                              lambda c=np_only: ByteTrack(c), plain, step, v))
    return cases


def roboflow_cases() -> tuple[list[Case], list[str]]:
    try:
        import supervision as sv
        import trackers
    except Exception as exc:  # ImportError or a broken install
        return [], [f"roboflow trackers: not importable ({type(exc).__name__}: {exc})"]

    def prepare(fr: Frame) -> Any:
        return sv.Detections(
            xyxy=fr.boxes.astype(np.float32),
            confidence=fr.scores.astype(np.float32),
            class_id=np.zeros(len(fr.boxes), dtype=int),
        )

    def step(t: Any, d: Any) -> Any:
        return t.update(d)

    v = _version("trackers")
    cases, skipped = [], []
    for cls_name, family in (("ByteTrackTracker", "bytetrack"), ("OCSORTTracker", "ocsort")):
        cls = getattr(trackers, cls_name, None)
        if cls is None:
            skipped.append(f"roboflow trackers {v}: has no {cls_name}")
            continue
        label = "ByteTrack" if family == "bytetrack" else "OC-SORT"
        cases.append(Case(f"trackers {label}", family, False, cls, prepare, step, v))
    return cases, skipped


def boxmot_cases() -> tuple[list[Case], list[str]]:
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            from boxmot import create_tracker
            from boxmot.trackers import TrackerSpec
    except Exception as exc:
        return [], [f"boxmot: not importable ({type(exc).__name__}: {exc})"]
    logging.getLogger("boxmot").setLevel(logging.WARNING)  # it logs every construction
    v = _version("boxmot")

    def prepare(fr: Frame) -> Any:
        dets = np.zeros((len(fr.boxes), 6))
        dets[:, :4] = fr.boxes
        dets[:, 4] = fr.scores
        return dets

    def step(t: Any, d: Any) -> Any:
        return t.update(d, None)

    cases, skipped = [], []
    for name, family, label in (
        ("bytetrack", "bytetrack", "ByteTrack"),
        ("ocsort", "ocsort", "OC-SORT"),
    ):
        cases.append(
            Case(
                f"boxmot {label}",
                family,
                False,
                lambda n=name: create_tracker(TrackerSpec(name=n)),
                prepare,
                step,
                v,
            )
        )
        # The C++ backend compiles itself on first use; we only use an existing build.
        try:
            from boxmot.native import _common as native_common

            built = [p for p in native_common.candidate_libraries(name) if p.exists()]
        except Exception as exc:
            skipped.append(f"boxmot {v} C++ {label}: no native backend ({exc})")
            continue
        if not built:
            skipped.append(
                f"boxmot {v} C++ {label}: library not built (it compiles on first use; see "
                "docs/speed.md: needs cmake, g++, libeigen3-dev, libopencv-dev)"
            )
            continue
        cases.append(
            Case(
                f"boxmot-cpp {label}",
                family,
                False,
                lambda n=name: create_tracker(TrackerSpec(name=n, backend="cpp")),
                prepare,
                step,
                v,
            )
        )
    return cases, skipped


def norfair_cases() -> tuple[list[Case], list[str]]:
    try:
        import norfair
    except Exception as exc:
        return [], [f"norfair: not importable ({type(exc).__name__}: {exc})"]

    def prepare(fr: Frame) -> Any:
        return [
            norfair.Detection(points=b.reshape(2, 2), scores=np.array([s, s]))
            for b, s in zip(fr.boxes, fr.scores, strict=True)
        ]

    def make() -> Any:
        return norfair.Tracker(distance_function="iou", distance_threshold=0.7)

    def step(t: Any, d: Any) -> Any:
        return t.update(detections=d)

    return [Case("norfair IoU", "other", False, make, prepare, step, _version("norfair"))], []


# --------------------------------------------------------------------------- timing
@dataclass
class Result:
    tracker: str
    family: str
    ours: bool
    n: int
    ms_per_frame: float
    fps: float
    repeats: int
    timed_frames: int
    median_frame_ms: float = math.nan
    cpu_ms_per_frame: float = math.nan
    repeat_ms: list[float] = field(default_factory=list)
    repeat_cpu_ms: list[float] = field(default_factory=list)
    mean_tracks: float = 0.0
    error: str = ""


def run_repeat(
    case: Case, stream: list[Frame], warmup: int, budget_s: float
) -> tuple[list[float], list[float], list[int], int]:
    """One repeat: a fresh tracker runs the stream; per timed frame, wall and CPU seconds.

    The clock covers what a user's loop does per frame: building the library's input
    container from the frame's arrays (our ``Detections`` with covariances where the
    tracker uses them, supervision's ``Detections``, norfair's list) and ``update()``.
    Frames before `warmup` are not timed; a warm-up still running at half the budget is
    cut short; the repeat stops once the budget is spent and it timed >= 3 frames.
    Returns (wall, cpu, output sizes, warm-up frames used).
    """
    tracker = case.make()
    wall: list[float] = []
    cpu: list[float] = []
    n_out: list[int] = []
    warm = warmup
    prepare, step = case.prepare, case.step
    start = time.perf_counter()
    gc.collect()
    gc.disable()
    try:
        for i, fr in enumerate(stream):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            out = step(tracker, prepare(fr))
            dt = time.perf_counter() - t0
            dc = time.thread_time() - c0
            elapsed = time.perf_counter() - start
            if i < warm:
                if elapsed > budget_s / 2:
                    warm = i + 1
                continue
            wall.append(dt)
            cpu.append(dc)
            n_out.append(len(out))
            if len(wall) >= 3 and elapsed > budget_s:
                break
    finally:
        gc.enable()
    return wall, cpu, n_out, warm


def time_cases(
    cases: list[Case], stream: list[Frame], warmup: int, repeats: int, budget_s: float,
    log: Callable[[str], None],
) -> list[Result]:
    """Time every case, repeats interleaved round-robin (case 1, case 2, ..., case 1, ...).

    Interleaving spreads a burst of load on a shared machine over all cases instead of
    one, so the ratios of one run stay comparable; the spread of the per-repeat times and
    of the per-repeat ratios (see :func:`paired_ratios`) says how noisy the run was.
    Each case's time is the median over its repeats of the mean per timed frame. A case
    whose repeat was cut short by the budget gets no further repeats.
    """
    per: dict[str, dict[str, Any]] = {c.name: {"ms": [], "cpu": [], "median": [], "done": False}
                                      for c in cases}
    # Prime every case once, untimed: numba compiles (or loads) its kernels and peers
    # import what they import lazily, outside any repeat and its budget.
    for case in cases:
        with contextlib.suppress(Exception), warnings.catch_warnings(), \
                contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            run_repeat(case, stream[:warmup + 5], warmup + 5, math.inf)
    for rep in range(repeats):
        for case in cases:
            acc = per[case.name]
            if acc["done"] or "error" in acc:
                continue
            try:
                with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                    warnings.simplefilter("ignore")
                    wall, cpu, n_out, warm = run_repeat(case, stream, warmup, budget_s)
            except Exception as exc:  # a peer failing must not stop the run
                acc["error"] = f"{type(exc).__name__}: {exc}"
                continue
            complete = len(wall) == len(stream) - warm
            if rep and not complete:
                acc["done"] = True
                continue
            acc["ms"].append(1e3 * sum(wall) / max(len(wall), 1))
            acc["cpu"].append(1e3 * sum(cpu) / max(len(wall), 1))
            acc["median"].append(1e3 * statistics.median(wall) if wall else math.nan)
            acc.update(timed=len(wall), warm=warm)
            if rep == 0:
                acc["tracks"] = float(np.mean(n_out)) if n_out else 0.0
            if not complete:
                acc["done"] = True
    results = []
    for case in cases:
        acc = per[case.name]
        if "error" in acc and not acc["ms"]:
            r = Result(case.name, case.family, case.ours, 0, math.nan, math.nan, 0, 0,
                       error=acc["error"])
            log(f"  {case.name:31s} {r.error}")
        else:
            ms = statistics.median(acc["ms"])
            r = Result(
                case.name, case.family, case.ours, 0, ms, 1e3 / ms if ms > 0 else math.inf,
                len(acc["ms"]), acc["timed"],
                median_frame_ms=statistics.median(acc["median"]),
                cpu_ms_per_frame=statistics.median(acc["cpu"]),
                repeat_ms=[round(x, 4) for x in acc["ms"]],
                repeat_cpu_ms=[round(x, 4) for x in acc["cpu"]],
                mean_tracks=acc["tracks"],
            )
            r.__dict__["warmup_used"] = acc["warm"]
            spread = f"{min(acc['ms']):.3f}-{max(acc['ms']):.3f}"
            log(f"  {case.name:31s} {ms:9.3f} ms/frame  (repeats {spread}, {r.repeats} "
                f"repeats, {r.timed_frames} frames, warm-up {acc['warm']}, "
                f"{r.mean_tracks:.0f} tracks out)")
        results.append(r)
    return results


def paired_ratios(results: list[Result], a: str, b: str) -> dict[str, float] | None:
    """Time of `b` over time of `a`, per interleaved repeat: median, min and max.

    Repeat k of every case ran back to back (round-robin), so pairing them cancels most
    of a load change that hits both; the min-max range is the noise of this run.
    """
    ra = next((r for r in results if r.tracker == a and not r.error), None)
    rb = next((r for r in results if r.tracker == b and not r.error), None)
    if ra is None or rb is None:
        return None
    ratios = [y / x for x, y in zip(ra.repeat_ms, rb.repeat_ms, strict=False) if x > 0]
    if not ratios:
        return None
    cpu = [y / x for x, y in zip(ra.repeat_cpu_ms, rb.repeat_cpu_ms, strict=False) if x > 0]
    return {"median": statistics.median(ratios), "min": min(ratios), "max": max(ratios),
            "of_medians": rb.ms_per_frame / ra.ms_per_frame, "pairs": len(ratios),
            # less exposed to other processes' load (reported beside, never deciding):
            "of_best_repeats": min(rb.repeat_ms) / min(ra.repeat_ms),
            "cpu_median": statistics.median(cpu) if cpu else math.nan}


def time_detections(stream: list[Frame], repeats: int) -> dict[str, float]:
    """Cost of building our ``Detections`` per frame (ms): validated, and the trusted path.

    ``with_covariances`` uses the stream's (diagonal) covariances, ``full_covariances``
    dense ones (``A A^T`` plus a diagonal, as a detector that predicts correlations gives)
    whose positive-semi-definiteness check needs a factorisation; ``trusted`` is
    :meth:`Detections.trusted` with covariances (copies of the arrays included).
    Per frame, in ms: the best of `repeats` passes over chunks of 25 frames (all builders
    interleaved per chunk).
    """
    from utrack_core import Detections

    rng = np.random.default_rng(1)
    full = []
    for fr in stream:
        a = rng.normal(0.0, 1.0, (len(fr.boxes), 4, 4))
        c = a @ a.swapaxes(1, 2) + fr.covariances
        full.append(0.5 * (c + c.swapaxes(1, 2)))
    builders: dict[str, Callable[[Frame, np.ndarray], Any]] = {
        "without_covariances": lambda fr, _: Detections(boxes=fr.boxes, scores=fr.scores),
        "with_covariances": lambda fr, _: Detections(
            boxes=fr.boxes, scores=fr.scores, covariances=fr.covariances),
        "full_covariances": lambda fr, c: Detections(
            boxes=fr.boxes, scores=fr.scores, covariances=c),
        "trusted": lambda fr, _: Detections.trusted(
            fr.boxes.copy(), fr.scores.copy(), None, fr.covariances.copy()),
    }
    # Short chunks, interleaved, best chunk: a per-call cost of microseconds is otherwise
    # dominated by whatever else the machine runs. "np.add(50)" is a reference call (one
    # ufunc on 50 floats) that shows how fast this machine ran NumPy calls meanwhile.
    a = np.zeros(50)
    builders["np.add(50)"] = lambda fr, _: np.add(a, a)
    chunks = [list(zip(stream[i:i + 25], full[i:i + 25], strict=True))
              for i in range(0, len(stream), 25)]
    best = dict.fromkeys(builders, math.inf)
    for _ in range(repeats):
        for chunk in chunks:
            for label, build in builders.items():
                t0 = time.perf_counter()
                for fr, c in chunk:
                    build(fr, c)
                best[label] = min(best[label], 1e3 * (time.perf_counter() - t0) / len(chunk))
    return best


#: Our trackers' stage functions, by stage: (module, attribute) pairs the profile wraps,
#: or ("kernels", field) for a field of the tracker's kernel set (trackers._backend).
STAGE_FUNCTIONS: dict[str, tuple[tuple[str, str], ...]] = {
    "predict": (("kernels", "predict_xyah"), ("kernels", "predict_sort")),
    "costs": (
        ("kernels", "iou_dense"),
        ("kernels", "giou_dense"),
        ("kernels", "first_round_cost"),
        ("kernels", "previous_obs"),
        ("utrack_core.matching", "_iou_pairs"),
        ("utrack_core.trackers._np_geom", "giou_pairs"),
    ),
    "matching": (
        ("utrack_core.matching", "_solve_augment"),
        ("utrack_core.matching", "_assign_augment"),
        ("utrack_core.matching", "_solve_full"),
        ("utrack_core.matching", "_assign_max_weight"),
        ("utrack_core.matching", "greedy_edges"),
    ),
    "update": (
        ("kernels", "update_rows"),
        ("kernels", "update_h"),
        ("kernels", "replay_sort"),
        ("kernels", "det_noise"),
    ),
    "ellipses": (("kernels", "ellipse_masks"), ("kernels", "relaxed"),
                 ("utrack_core.trackers._np_geom", "entropy"),
                 ("kernels", "rel_uncertainty")),
}
STAGES = tuple(STAGE_FUNCTIONS)


@contextlib.contextmanager
def stage_timers(tracker: Any) -> Iterator[dict[str, float]]:
    """Wrap our trackers' stage functions with timers (used by the profile only).

    Kernel-set fields are wrapped on `tracker` itself (its ``_k``); every module of the
    package that holds a stage function gets the wrapper, so internal calls are seen too.
    A stage function called inside another one counts for the outer. Functions that do
    not exist are skipped.
    """
    import dataclasses

    acc = dict.fromkeys(STAGES, 0.0)
    depth = [0]
    saved: list[tuple[Any, str, Any]] = []

    def wrap(fn: Any, stage: str) -> Any:
        def wrapped(*a: Any, **k: Any) -> Any:
            if depth[0]:
                return fn(*a, **k)
            depth[0] += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[stage] += time.perf_counter() - t0
                depth[0] -= 1

        return wrapped

    kern = getattr(tracker, "_k", None)
    if kern is not None:
        fields = {
            attr: wrap(getattr(kern, attr), stage)
            for stage, names in STAGE_FUNCTIONS.items()
            for module_name, attr in names
            if module_name == "kernels" and getattr(kern, attr) is not None  # fused: numba
        }
        tracker._k = dataclasses.replace(kern, **fields)
    for stage, names in STAGE_FUNCTIONS.items():
        for module_name, attr in names:
            if module_name == "kernels":
                continue
            try:
                module = importlib.import_module(module_name)
            except ImportError:
                continue
            fn = getattr(module, attr, None)
            if fn is None:
                continue
            wrapped = wrap(fn, stage)
            # By identity: the trackers import the private kernels under other names.
            for mod in list(sys.modules.values()):
                if not getattr(mod, "__name__", "").startswith("utrack_core"):
                    continue
                for name, value in list(vars(mod).items()):
                    if value is fn:
                        saved.append((mod, name, fn))
                        setattr(mod, name, wrapped)
    try:
        yield acc
    finally:
        for mod, attr, fn in saved:
            setattr(mod, attr, fn)
        if kern is not None:
            tracker._k = kern


def profile_case(case: Case, stream: list[Frame], warmup: int) -> dict[str, float]:
    """Per-stage ms/frame of one of our trackers (one pass; wrappers add a little)."""
    inputs = [case.prepare(fr) for fr in stream]
    tracker = case.make()
    for inp in inputs[:warmup]:
        case.step(tracker, inp)
    with stage_timers(tracker) as acc:
        t0 = time.perf_counter()
        for inp in inputs[warmup:]:
            case.step(tracker, inp)
        total = time.perf_counter() - t0
    n = max(len(inputs) - warmup, 1)
    prof = {s: 1e3 * acc[s] / n for s in STAGES}
    prof["other"] = max(1e3 * total / n - sum(prof.values()), 0.0)
    prof["total"] = 1e3 * total / n
    return prof


def time_empty_frames(case: Case, stream: list[Frame], warmup: int, repeats: int = 200) -> float:
    """``update()`` with zero detections on a tracker that holds N tracks, ms (median)."""
    from utrack_core import Detections

    empty = Detections.empty()
    samples = []
    tracker = case.make()
    inputs = [case.prepare(fr) for fr in stream[:warmup]]
    for inp in inputs:
        case.step(tracker, inp)
    for _ in range(repeats):
        # one empty frame followed by a normal one, so the tracker does not empty out
        t0 = time.perf_counter()
        tracker.update(empty)
        samples.append(time.perf_counter() - t0)
        case.step(tracker, inputs[-1])
    return 1e3 * statistics.median(samples)


def solver_floor(stream: list[Frame], warmup: int) -> dict[str, float]:
    """Time one dense assignment of the first-round ByteTrack cost, per solver (ms)."""
    from utrack_core.boxes import box_iou
    from utrack_core.config import ByteTrackConfig
    from utrack_core.trackers import ByteTrack

    t = ByteTrack(ByteTrackConfig(backend="numpy"))
    for fr in stream[:warmup]:
        from utrack_core import Detections

        t.update(Detections(boxes=fr.boxes, scores=fr.scores))
    fr = stream[warmup]
    tracks = t.update(Detections(boxes=fr.boxes, scores=fr.scores))
    nxt = stream[warmup + 1]
    cost = 1.0 - box_iou(tracks.boxes, nxt.boxes) * nxt.scores[None, :]
    out: dict[str, float] = {}
    solvers: list[tuple[str, Callable[[], Any]]] = []
    with contextlib.suppress(ImportError):
        from scipy.optimize import linear_sum_assignment

        solvers.append(("scipy", lambda: linear_sum_assignment(cost)))
    with contextlib.suppress(ImportError):
        import lap

        solvers.append(("lap.lapjv", lambda: lap.lapjv(cost, extend_cost=True, cost_limit=0.9)))
        if hasattr(lap, "lapjvr"):
            solvers.append(("lapx.lapjvr", lambda: lap.lapjvr(cost, cost_limit=0.9)))
    for name, fn in solvers:
        samples = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
        out[name] = 1e3 * statistics.median(samples)
    out["shape"] = list(cost.shape)  # type: ignore[assignment]
    return out


def import_time(repeats: int) -> dict[str, Any]:
    """``import utrack_core`` in fresh interpreters, in ms (median).

    Measured with bytecode caching on (a private ``PYTHONPYCACHEPREFIX``, warmed by one
    untimed run), as an installed package is imported. ``total`` includes NumPy's own
    import; ``own`` is with NumPy already imported. Also lists heavy optional modules that
    the import loaded (there must be none).
    """
    code = (
        "import sys, time; t0 = time.perf_counter(); import numpy; t1 = time.perf_counter(); "
        "import utrack_core, utrack_core.trackers; t2 = time.perf_counter(); "
        "bad = sorted({'scipy', 'lap', 'torch', 'cv2', 'trackeval'} & set(sys.modules)); "
        "print((t2 - t0) * 1e3, (t2 - t1) * 1e3, ','.join(bad) or '-')"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPYCACHEPREFIX=cache)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        total, own, loaded = [], [], "-"
        for i in range(repeats + 1):
            res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True, cwd=REPO, env=env)
            t, o, loaded = res.stdout.split()
            if i:  # the first run fills the bytecode cache
                total.append(float(t))
                own.append(float(o))
    return {"median_ms": statistics.median(own), "own_ms": statistics.median(own),
            "total_with_numpy_ms": statistics.median(total), "samples_own_ms": own,
            "heavy_modules_loaded": [] if loaded == "-" else loaded.split(",")}


_STARTUP = """
import json, time
t0 = time.perf_counter()
import numpy as np
from utrack_core import Detections
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack
t1 = time.perf_counter()
trackers = [ByteTrack(), ByteTrack(uncertaintytrack("bytetrack")), OCSORT(),
            OCSORT(uncertaintytrack("ocsort"))]
t2 = time.perf_counter()
rng = np.random.default_rng(0)
xy = rng.uniform(0, 1000, (30, 2))
boxes = np.column_stack([xy, xy + rng.uniform(20, 80, (30, 2))])
covs = np.zeros((30, 4, 4))
covs[:, range(4), range(4)] = rng.uniform(1, 20, (30, 4))
for i in range(6):
    d = Detections(boxes=boxes + i, scores=np.full(30, 0.9), covariances=covs)
    for t in trackers:
        t.update(d if i != 4 else d[:0])
t3 = time.perf_counter()
print(json.dumps({"import_ms": (t1 - t0) * 1e3, "construct_ms": (t2 - t1) * 1e3,
                  "first_frames_ms": (t3 - t2) * 1e3, "backend": trackers[0]._k.name}))
"""


def startup_time() -> dict[str, Any]:
    """One-off cost of a fresh process: import, build the four trackers, run 6 frames each.

    With the NumPy kernels and with the numba kernels named explicitly
    (``UTRACK_BACKEND=numba``) on their compilation cache (warm after the first run of an
    installation). What a fresh installation pays is :func:`cold_start`'s subject.
    """
    from utrack_core.trackers._backend import _numba_available

    out: dict[str, Any] = {}
    runs = ["numpy"] + (["numba"] if _numba_available() else [])
    for name in runs:
        env = dict(os.environ, UTRACK_BACKEND=name)
        for attempt in range(2):  # the first numba run of an installation fills its cache
            res = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True,
                                 text=True, check=True, cwd=REPO, env=env)
            if name == "numpy" or attempt:
                out[f"{name} (warm cache)" if name == "numba" else name] = json.loads(
                    res.stdout.strip().splitlines()[-1])
                break
    return out


# --------------------------------------------------------------------------- environment
def environment() -> dict[str, Any]:
    cpu = platform.processor() or ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    sha = ""
    with contextlib.suppress(Exception):
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=REPO, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], capture_output=True, text=True, cwd=REPO, check=True
        ).stdout.strip()
        sha += "+dirty" if dirty else ""
    versions = {"python": platform.python_version(), "numpy": np.__version__}
    for dist in (
        "utrack-core",
        "scipy",
        "lap",
        "lapx",
        "trackers",
        "supervision",
        "boxmot",
        "torch",
        "norfair",
    ):
        versions[dist] = _version(dist)
    threads = {
        k: os.environ.get(k, "")
        for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    }
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "git_sha": sha,
        "versions": versions,
        "thread_env": threads,
        "load_average": list(os.getloadavg()),
    }


# --------------------------------------------------------------------------- report
def _fmt_ratio(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.1f}x"


def speedups(results: list[Result]) -> None:
    """Attach the ratio to the fastest peer (same algorithm, and any peer) at each N."""
    for n in sorted({r.n for r in results}):
        rows = [r for r in results if r.n == n and not r.error]
        peers = [r for r in rows if not r.ours]
        fastest_any = min((r.ms_per_frame for r in peers), default=None)
        for r in rows:
            same = [p.ms_per_frame for p in peers if p.family == r.family]
            best = min(same, default=None)
            r.__dict__["vs_fastest_same_algorithm_peer"] = (
                None if best is None else best / r.ms_per_frame
            )
            r.__dict__["vs_fastest_peer"] = (
                None if fastest_any is None else fastest_any / r.ms_per_frame
            )


def check_targets(
    results: list[Result], imp: dict[str, Any], per_n: dict[str, dict[str, Any]],
    cold: dict[str, Any] | None,
) -> list[dict[str, Any]]:
    """The targets of issue #16 (and the earlier large-N and import ones) on this run.

    Reported, never asserted. Ratios between trackers are paired per interleaved repeat
    (:func:`paired_ratios`): the median decides, the min-max range is printed with it, and
    so are the ratio of the two best repeats and the median ratio of CPU (thread) time,
    which other processes' load disturbs less than wall time.
    """
    out: list[dict[str, Any]] = []

    def add(target: str, ok: bool | None, detail: str, goal: bool = False) -> None:
        # goal=True: a figure issue #16 does not ask for (its UncertaintyTrack targets name
        # the `fast` extra); printed as "goal reached" / "goal not reached", not met/missed.
        if ok is None:
            status = "not measured"
        elif goal:
            status = "goal reached" if ok else "goal not reached"
        else:
            status = "met" if ok else "missed"
        out.append({"target": target, "status": status, "detail": detail})

    def ratio_target(
        n: int, fast: str, slow: str, factor: float, label: str, goal: bool = False
    ) -> None:
        rows = [r for r in results if r.n == n]
        pr = paired_ratios(rows, fast, slow)
        if pr is None:
            add(label, None, f"needs {fast} and {slow} at N={n}", goal)
            return
        add(label, pr["median"] >= factor,
            f"{pr['median']:.2f}x (repeats {pr['min']:.2f}-{pr['max']:.2f}x, "
            f"{pr['pairs']} pairs; best repeats {pr['of_best_repeats']:.2f}x, CPU time "
            f"{pr['cpu_median']:.2f}x) = {slow} / {fast}", goal)

    for b in ("numba", "numpy"):
        goal = b == "numpy"  # the UncertaintyTrack targets are asked with the `fast` extra
        ratio_target(50, f"utrack ByteTrack [{b}]", "trackers ByteTrack", 4.0,
                     f"ByteTrack [{b}] N=50 >= 4x trackers ByteTrack")
        ratio_target(50, f"utrack UT-ByteTrack [{b}]", "trackers ByteTrack", 5.0,
                     f"UT-ByteTrack [{b}] N=50 >= 5x trackers ByteTrack", goal)
        ratio_target(50, f"utrack UT-OC-SORT [{b}]", "trackers OC-SORT", 5.0,
                     f"UT-OC-SORT [{b}] N=50 >= 5x trackers OC-SORT", goal)
        ratio_target(50, f"utrack UT-ByteTrack-cal [{b}]", "trackers ByteTrack", 5.0,
                     f"UT-ByteTrack-cal [{b}] N=50 >= 5x trackers ByteTrack (calibrated "
                     "variant; the target names the paper preset)", goal)
        rows = [r for r in results if r.n == 50]
        for ut in ("UT-ByteTrack", "UT-ByteTrack-cal"):
            pr = paired_ratios(rows, f"utrack ByteTrack [{b}]", f"utrack {ut} [{b}]")
            add(f"{ut} [{b}] N=50 <= 1.15x our ByteTrack [{b}]",
                None if pr is None else pr["median"] <= 1.15,
                "not timed" if pr is None else
                f"{pr['median']:.2f}x (repeats {pr['min']:.2f}-{pr['max']:.2f}x; best repeats "
                f"{pr['of_best_repeats']:.2f}x, CPU time {pr['cpu_median']:.2f}x)", goal)
        for n in (500, 1000):
            peers = [r for r in results if r.n == n and not r.ours and r.family == "bytetrack"
                     and not r.error]
            if peers:
                best = min(peers, key=lambda r: r.ms_per_frame)
                ratio_target(n, f"utrack ByteTrack [{b}]", best.tracker, 5.0,
                             f"ByteTrack [{b}] N={n} >= 5x the fastest ByteTrack peer")
    # The same target read literally on what `pip install utrack-core` (NumPy alone) runs:
    # the NumPy kernels *and* the pure-NumPy assignment solver.
    ratio_target(50, "utrack ByteTrack [numpy, NumPy-only solver]", "trackers ByteTrack", 4.0,
                 "ByteTrack [numpy, NumPy-only solver] N=50 >= 4x trackers ByteTrack (an "
                 "installation with NumPy alone: no SciPy, no lap)")
    det = per_n.get("50", {}).get("detections_construction_ms")
    if det:
        us = 1e3 * det["with_covariances"]
        add("Detections with covariances, N=50, built and validated in <= 15 us", us <= 15.0,
            f"{us:.1f} us (full covariances {1e3 * det['full_covariances']:.1f} us, "
            f"trusted {1e3 * det['trusted']:.1f} us; a reference np.add on 50 floats took "
            f"{1e3 * det['np.add(50)']:.2f} us in this run)")
    if cold and "default_s" in cold:
        add("fresh process, numba installed, empty NUMBA_CACHE_DIR, 30 frames UT-ByteTrack: "
            "the default runs NumPy and writes no file", cold["default_backend"] == "numpy"
            and cold["default_cache_files"] == 0,
            f"{cold['default_s']:.2f} s on {cold['default_backend']}, "
            f"{cold['default_cache_files']} files in the cache; UTRACK_BACKEND=numba "
            f"{cold['numba_cold_s']:.1f} s compiling in the foreground, then "
            f"{cold['numba_warm_s']:.2f} s from the cache")
    imp_ms = imp.get("median_ms")
    if imp_ms is not None:
        add("import utrack_core < 100 ms", imp_ms < 100,
            f"{imp_ms:.1f} ms with NumPy already imported; "
            f"{imp['total_with_numpy_ms']:.1f} ms including NumPy's own import")
    return out


_COLD = """
import time
t0 = time.perf_counter()
import numpy as np
from utrack_core import Detections
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import ByteTrack
import sys
sys.path.insert(0, "benchmarks")
from speed import make_stream
stream = make_stream(50, 30, 0)
tracker = ByteTrack(uncertaintytrack("bytetrack"))
for fr in stream:
    tracker.update(Detections(boxes=fr.boxes, scores=fr.scores, covariances=fr.covariances))
print(tracker._k.name, time.perf_counter() - t0)
"""


def cold_start(repeats: int) -> dict[str, Any]:
    """A fresh process running 30 frames of UT-ByteTrack (N = 50), whole process timed.

    Each repeat with its own empty ``NUMBA_CACHE_DIR`` (a fresh installation with numba):
    ``default_s``, the default ``backend="auto"`` (NumPy: it must write nothing into the
    cache, ``default_cache_files``); ``numba_cold_s``, ``UTRACK_BACKEND=numba``, which
    compiles the kernels this configuration calls in the foreground and caches them;
    ``numba_warm_s``, one more fresh process on that cache. Medians over `repeats`.
    """
    import importlib.util

    if importlib.util.find_spec("numba") is None:
        return {"skipped": "numba is not installed"}
    base = {k: v for k, v in os.environ.items() if k != "UTRACK_BACKEND"}

    def run(env: dict[str, str]) -> tuple[str, float]:
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", _COLD], capture_output=True, text=True,
                             check=True, cwd=REPO, env=env)
        wall = time.perf_counter() - t0
        return res.stdout.split()[0], wall

    samples: dict[str, list[float]] = {"default_s": [], "numba_cold_s": [], "numba_warm_s": []}
    names: dict[str, Any] = {"default_cache_files": 0}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(base, NUMBA_CACHE_DIR=cache)
            names["default_backend"], wall = run(env)
            samples["default_s"].append(wall)
            names["default_cache_files"] += sum(1 for _ in Path(cache).rglob("*"))
            env["UTRACK_BACKEND"] = "numba"
            for key in ("numba_cold_s", "numba_warm_s"):
                names["numba_backend"], wall = run(env)
                samples[key].append(wall)
    out: dict[str, Any] = {k: statistics.median(v) for k, v in samples.items()}
    out.update(names)
    out["samples"] = samples
    return out


def print_table(results: list[Result]) -> None:
    for n in sorted({r.n for r in results}):
        print(f"\nN = {n}")
        print(
            f"  {'tracker':31s} {'ms/frame':>10s} {'frames/s':>10s} {'vs same-algo peer':>18s}"
            f" {'vs any peer':>12s} {'cpu ms':>8s} {'median':>8s} {'reps':>5s}"
        )
        rows = sorted(
            (r for r in results if r.n == n), key=lambda r: (r.family, not r.ours, r.tracker)
        )
        for r in rows:
            if r.error:
                print(f"  {r.tracker:31s} failed: {r.error}")
                continue
            print(
                f"  {r.tracker:31s} {r.ms_per_frame:10.3f} {r.fps:10.1f} "
                f"{_fmt_ratio(r.__dict__.get('vs_fastest_same_algorithm_peer')):>18s} "
                f"{_fmt_ratio(r.__dict__.get('vs_fastest_peer')):>12s} "
                f"{r.cpu_ms_per_frame:8.3f} {r.median_frame_ms:8.3f} {r.repeats:5d}"
            )


def write_outputs(path: Path, payload: dict[str, Any], results: list[Result]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=float))
    csv_path = path.with_suffix(".csv")
    fields = [
        "tracker",
        "family",
        "ours",
        "n",
        "ms_per_frame",
        "fps",
        "vs_fastest_same_algorithm_peer",
        "vs_fastest_peer",
        "cpu_ms_per_frame",
        "median_frame_ms",
        "repeats",
        "timed_frames",
        "mean_tracks",
        "error",
    ]
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in results:
            w.writerow(r.__dict__)
    return csv_path


# --------------------------------------------------------------------------- main
def frames_for(n: int, quick: bool) -> int:
    if quick:
        return 40
    return {10: 300, 50: 300, 200: 200, 500: 120, 1000: 80}.get(n, 100)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="benchmarks/speed.py", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: N = 10, 50; few frames")
    parser.add_argument(
        "--n", type=int, nargs="+", help="object counts (default 10 50 200 500 1000)"
    )
    parser.add_argument("--frames", type=int, help="frames per stream, warm-up included")
    parser.add_argument("--warmup", type=int, help="untimed frames at the start (default 20)")
    parser.add_argument("--repeats", type=int, help="repeats per case (median; default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--budget",
        type=float,
        default=30.0,
        help="seconds per (tracker, N) case before repeats/frames are cut short",
    )
    parser.add_argument("--ours-only", action="store_true", help="skip every peer")
    parser.add_argument("--no-profile", action="store_true", help="skip the per-stage profile")
    parser.add_argument("--no-cold-start", action="store_true",
                        help="skip the fresh-process cold-start runs (always skipped by --quick)")
    parser.add_argument("--cold-repeats", type=int, default=2,
                        help="repeats of the cold-start measurement (default 2)")
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    args = parser.parse_args(argv)

    ns = tuple(args.n) if args.n else (QUICK_NS if args.quick else FULL_NS)
    warmup = args.warmup if args.warmup is not None else (5 if args.quick else 20)
    repeats = args.repeats if args.repeats is not None else (2 if args.quick else 5)
    env = environment()
    command = (
        " ".join([Path(sys.executable).name, *sys.argv])
        if argv is None
        else " ".join(["benchmarks/speed.py", *argv])
    )
    print(f"command: {command}")
    print(f"date: {env['date']}  git: {env['git_sha']}")
    print(f"machine: {env['cpu']} ({env['cpu_count']} CPUs), {env['platform']}")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in env["versions"].items()))
    print(f"seed: {args.seed}  N: {list(ns)}  warm-up frames: {warmup}  repeats: {repeats}")
    print("load average at start: " + ", ".join(f"{x:.2f}" for x in env["load_average"]))

    cases = our_cases()
    skipped: list[str] = []
    if not args.ours_only:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for factory in (roboflow_cases, boxmot_cases, norfair_cases):
                c, s = factory()
                cases += c
                skipped += s
    logging.getLogger().setLevel(logging.WARNING)
    for s in skipped:
        print(f"skipped: {s}")
    print("timed: " + ", ".join(c.name for c in cases))

    imp = import_time(3 if args.quick else 7)
    print(
        f"import utrack_core: {imp['own_ms']:.1f} ms with NumPy already imported, "
        f"{imp['total_with_numpy_ms']:.1f} ms including NumPy (median of "
        f"{len(imp['samples_own_ms'])}); heavy modules loaded: "
        f"{imp['heavy_modules_loaded'] or 'none'}"
    )

    startup = startup_time()
    for label, st in startup.items():
        print(
            f"fresh process, {label}: import {st['import_ms']:.0f} ms, 4 trackers built in "
            f"{st['construct_ms']:.0f} ms, their first 6 frames {st['first_frames_ms']:.0f} ms"
        )

    cold: dict[str, Any] | None = None
    if not (args.quick or args.no_cold_start):
        cold = cold_start(args.cold_repeats)
        if "skipped" in cold:
            print(f"cold start: skipped ({cold['skipped']})")
        else:
            print(
                f"cold start (fresh process, 30 frames UT-ByteTrack N=50, empty "
                f"NUMBA_CACHE_DIR, median of {args.cold_repeats}): default "
                f"{cold['default_s']:.2f} s (ran {cold['default_backend']}, "
                f"{cold['default_cache_files']} files cached); UTRACK_BACKEND=numba "
                f"{cold['numba_cold_s']:.2f} s compiling, then {cold['numba_warm_s']:.2f} s "
                f"from the cache"
            )

    results: list[Result] = []
    profiles: dict[str, dict[str, dict[str, float]]] = {}
    extras: dict[str, dict[str, Any]] = {}
    for n in ns:
        n_frames = args.frames or frames_for(n, args.quick)
        stream = make_stream(n, n_frames, args.seed)
        n_dets = float(np.mean([len(f.boxes) for f in stream]))
        print(
            f"\n== N = {n}: {n_frames} frames, {n_dets:.0f} detections/frame on average", flush=True
        )
        for r in time_cases(cases, stream, warmup, repeats, args.budget,
                            lambda line: print(line, flush=True)):
            r.n = n
            results.append(r)
        ours = [c for c in cases if c.ours]
        extras[str(n)] = {
            "detections_per_frame": n_dets,
            "detections_construction_ms": time_detections(stream, 5),
        }
        extras[str(n)]["empty_frame_ms"] = {
            c.name: time_empty_frames(c, stream, warmup) for c in ours
        }
        with contextlib.suppress(Exception):
            extras[str(n)]["dense_solver_ms"] = solver_floor(stream, warmup)
        if not args.no_profile:
            profiles[str(n)] = {c.name: profile_case(c, stream, warmup) for c in ours}

    speedups(results)
    print_table(results)

    print("\nUncertaintyTrack extra cost over the plain baseline (ms/frame):")
    ut_cost: dict[str, dict[str, float]] = {}
    for base, ut in [
        (f"utrack {a} [{b}]", f"utrack UT-{a}{v} [{b}]")
        for b in our_backends()
        for a, v in (("ByteTrack", ""), ("ByteTrack", "-cal"), ("OC-SORT", ""))
    ]:
        for n in ns:
            b = next((r for r in results if r.tracker == base and r.n == n), None)
            u = next((r for r in results if r.tracker == ut and r.n == n), None)
            if b and u and not (b.error or u.error):
                extra = u.ms_per_frame - b.ms_per_frame
                ut_cost.setdefault(ut, {})[str(n)] = extra
                pr = paired_ratios([r for r in results if r.n == n], base, ut)
                spread = "" if pr is None else (
                    f", per repeat x{pr['median']:.2f} ({pr['min']:.2f}-{pr['max']:.2f})")
                print(
                    f"  {ut:31s} N={n:5d}: {u.ms_per_frame:8.3f} vs {b.ms_per_frame:8.3f} "
                    f"(+{extra:.3f} ms, x{u.ms_per_frame / b.ms_per_frame:.2f}{spread})"
                )

    print("\nDetections construction (inside every timed frame above; us/frame) and an empty "
          "frame (ms):")
    for n in ns:
        e = extras[str(n)]
        dc = e["detections_construction_ms"]
        empty = ", ".join(
            f"{k.removeprefix('utrack ')} {v:.3f}" for k, v in e["empty_frame_ms"].items()
        )
        print(
            f"  N={n:5d}: Detections {1e3 * dc['without_covariances']:.1f} us / with "
            f"covariances {1e3 * dc['with_covariances']:.1f} us / full covariances "
            f"{1e3 * dc['full_covariances']:.1f} us / trusted {1e3 * dc['trusted']:.1f} us "
            f"(reference call np.add(50) {1e3 * dc['np.add(50)']:.2f} us); "
            f"empty frame: {empty}"
        )
        if "dense_solver_ms" in e:
            ds = e["dense_solver_ms"]
            print(
                f"           dense first-round assignment {tuple(ds['shape'])}: "
                + ", ".join(f"{k} {v:.3f}" for k, v in ds.items() if k != "shape")
            )

    if profiles:
        print("\nPer-stage profile of our trackers (ms/frame; stage wrappers add a little):")
        for n, per in profiles.items():
            for name, prof in per.items():
                print(
                    f"  N={int(n):5d} {name:22s} "
                    + "  ".join(f"{k} {v:.3f}" for k, v in prof.items())
                )

    targets = check_targets(results, imp, extras, cold)
    print("\nTargets:")
    for t in targets:
        print(f"  [{t['status']}] {t['target']}: {t['detail']}")

    payload = {
        "command": command,
        "config": {
            "n": list(ns),
            "seed": args.seed,
            "warmup": warmup,
            "repeats": repeats,
            "frames": {str(n): args.frames or frames_for(n, args.quick) for n in ns},
            "budget_s": args.budget,
            "quick": args.quick,
        },
        "environment": env,
        "skipped": skipped,
        "import_time": imp,
        "startup": startup,
        "cold_start": cold,
        "results": [r.__dict__ for r in results],
        "uncertainty_extra_ms": ut_cost,
        "per_n": extras,
        "profile_ms": profiles,
        "targets": targets,
    }
    env["load_average_end"] = list(os.getloadavg())
    print("\nload average at the end: " + ", ".join(f"{x:.2f}" for x in env["load_average_end"]))
    csv_path = write_outputs(args.output, payload, results)
    print(f"\nwrote {args.output} and {csv_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

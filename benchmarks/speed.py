"""Per-frame speed of our trackers and of their peers on one seeded synthetic stream.

Run from the repository root::

    python benchmarks/speed.py                      # full run (N = 10 50 200 500 1000)
    python benchmarks/speed.py --quick              # smoke run: small N, few frames
    python benchmarks/speed.py --output out.json    # results as JSON, plus a CSV beside it

The script installs nothing. Peers (roboflow ``trackers``, ``boxmot`` Python and C++
backends, ``norfair``) are timed when they are importable in the running interpreter and
skipped with a printed reason otherwise; docs/speed.md says how to install them in a
separate environment. Every tracker sees the identical stream (same boxes and scores per
frame, same order); only ``update()`` is timed, warm-up frames are excluded, each case is
repeated and the median is reported. Building each library's input objects (our
``Detections``, supervision's ``Detections``, norfair's ``Detection`` list) is done before
timing; the cost of our ``Detections`` construction is reported separately.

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
        ut_oc = replace(uncertaintytrack("ocsort"), backend=b)
        cases += [
            Case(f"utrack ByteTrack [{b}]", "bytetrack", True, lambda c=bt: ByteTrack(c), plain,
                 step, v),
            Case(f"utrack UT-ByteTrack [{b}]", "bytetrack", True, lambda c=ut_bt: ByteTrack(c),
                 with_cov, step, v),
            Case(f"utrack OC-SORT [{b}]", "ocsort", True, lambda c=oc: OCSORT(c), plain, step, v),
            Case(f"utrack UT-OC-SORT [{b}]", "ocsort", True, lambda c=ut_oc: OCSORT(c),
                 with_cov, step, v),
        ]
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
    mean_tracks: float = 0.0
    error: str = ""


def time_case(case: Case, stream: list[Frame], warmup: int, repeats: int, budget_s: float) -> Result:
    """Median over repeats of the mean ``update()`` time per timed frame.

    Each repeat builds a fresh tracker and fresh inputs (some peers mutate them) and runs
    the stream; frames before `warmup` are not timed. A case gets `budget_s` seconds: a
    warm-up still running at half of it is cut short (reported as ``warmup_used``), a
    repeat stops once the budget is spent and it has timed at least 3 frames, and no
    further repeat starts.
    """
    per_repeat: list[float] = []
    cpu_repeat: list[float] = []
    frame_ms: list[float] = []
    timed = 0
    warm_used = warmup
    n_out: list[int] = []
    start_case = time.perf_counter()
    for _ in range(repeats):
        inputs = [case.prepare(fr) for fr in stream]
        tracker = case.make()
        times: list[float] = []
        cpu = 0.0
        gc.collect()
        gc.disable()
        try:
            warm = warmup
            for i, inp in enumerate(inputs):
                c0 = time.thread_time()
                t0 = time.perf_counter()
                out = case.step(tracker, inp)
                dt = time.perf_counter() - t0
                dc = time.thread_time() - c0
                elapsed = time.perf_counter() - start_case
                if i < warm:
                    if elapsed > budget_s / 2 and not per_repeat:
                        warm = warm_used = i + 1
                    continue
                times.append(dt)
                cpu += dc
                if not per_repeat:
                    n_out.append(len(out))
                if len(times) >= 3 and elapsed > budget_s:
                    break
        finally:
            gc.enable()
        complete = len(times) == len(inputs) - warm
        if per_repeat and not complete:
            break  # a repeat cut short by the budget does not replace complete ones
        per_repeat.append(1e3 * sum(times) / max(len(times), 1))
        cpu_repeat.append(1e3 * cpu / max(len(times), 1))
        frame_ms.append(1e3 * statistics.median(times) if times else math.nan)
        timed = len(times)
        if time.perf_counter() - start_case > budget_s:
            break
    ms = statistics.median(per_repeat)
    r = Result(
        case.name, case.family, case.ours, 0, ms, 1e3 / ms if ms > 0 else math.inf,
        len(per_repeat), timed,
        median_frame_ms=statistics.median(frame_ms),
        cpu_ms_per_frame=statistics.median(cpu_repeat),
        repeat_ms=[round(x, 4) for x in per_repeat],
        mean_tracks=float(np.mean(n_out)) if n_out else 0.0,
    )
    r.__dict__["warmup_used"] = warm_used
    return r


def time_detections(stream: list[Frame], repeats: int) -> dict[str, float]:
    """Cost of building our ``Detections`` (validation included), per frame, in ms."""
    from utrack_core import Detections

    out = {}
    for label, with_cov in (("without_covariances", False), ("with_covariances", True)):
        best = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for fr in stream:
                Detections(
                    boxes=fr.boxes,
                    scores=fr.scores,
                    covariances=fr.covariances if with_cov else None,
                )
            best.append(1e3 * (time.perf_counter() - t0) / len(stream))
        out[label] = statistics.median(best)
    return out


#: Our trackers' stage functions, by stage: (module, attribute) pairs the profile wraps,
#: or ("kernels", field) for a field of the tracker's kernel set (trackers._backend).
STAGE_FUNCTIONS: dict[str, tuple[tuple[str, str], ...]] = {
    "predict": (("kernels", "predict_xyah"), ("kernels", "predict_sort")),
    "costs": (
        ("kernels", "iou_dense"),
        ("kernels", "giou_dense"),
        ("kernels", "first_round_cost"),
        ("kernels", "previous_obs"),
        ("utrack_core.trackers._assign", "iou_pairs"),
        ("utrack_core.trackers._common", "giou_pairs"),
    ),
    "matching": (
        ("utrack_core.trackers._assign", "solve_augment"),
        ("utrack_core.trackers._assign", "assign_augment"),
        ("utrack_core.trackers._assign", "solve_full"),
        ("utrack_core.trackers._assign", "assign_max_weight"),
        ("utrack_core.trackers._common", "greedy_in_order"),
    ),
    "update": (
        ("kernels", "update_rows"),
        ("kernels", "update_h"),
        ("kernels", "replay_sort"),
        ("kernels", "det_noise"),
    ),
    "ellipses": (("kernels", "ellipse_masks"), ("kernels", "relaxed"), ("kernels", "entropy")),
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
            if module_name == "kernels"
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
            for mod in list(sys.modules.values()):
                if getattr(mod, "__name__", "").startswith("utrack_core") and (
                    getattr(mod, attr, None) is fn
                ):
                    saved.append((mod, attr, fn))
                    setattr(mod, attr, wrapped)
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
    from utrack_core.trackers import ByteTrack

    t = ByteTrack()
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

    Per backend; for numba with an empty compilation cache (``NUMBA_CACHE_DIR`` pointing
    to a new directory: every kernel compiles) and again with that cache filled (what
    every later process of an installation pays).
    """
    from utrack_core.trackers._backend import _numba_available

    out: dict[str, Any] = {}
    runs = [("numpy", None)]
    if _numba_available():
        runs += [("numba (cold cache)", "cold"), ("numba (warm cache)", "warm")]
    with tempfile.TemporaryDirectory() as cache:
        for label, mode in runs:
            env = dict(os.environ, UTRACK_BACKEND="numpy" if mode is None else "numba")
            if mode is not None:
                env["NUMBA_CACHE_DIR"] = cache
            res = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True,
                                 text=True, check=True, cwd=REPO, env=env)
            out[label] = json.loads(res.stdout.strip().splitlines()[-1])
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


def check_targets(results: list[Result], imp: dict[str, Any]) -> list[dict[str, Any]]:
    """The issue's targets, evaluated on this run (reported, never asserted)."""
    by = {(r.tracker, r.n): r for r in results if not r.error}

    def ms(name: str, n: int) -> float | None:
        r = by.get((name, n))
        return None if r is None else r.ms_per_frame

    def fastest_peer(n: int, family: str) -> tuple[str, float] | None:
        peers = [
            (r.tracker, r.ms_per_frame)
            for r in results
            if r.n == n and not r.ours and r.family == family and not r.error
        ]
        return min(peers, key=lambda p: p[1]) if peers else None

    out = []

    def add(
        target: str, ours: float | None, ref: float | None, factor: float, ref_name: str
    ) -> None:
        if ours is None or ref is None:
            out.append({"target": target, "status": "not measured", "detail": f"needs {ref_name}"})
            return
        ratio = ref / ours
        out.append(
            {
                "target": target,
                "status": "met" if ratio >= factor else "missed",
                "detail": f"{ratio:.2f}x vs {ref_name} ({ours:.3f} vs {ref:.3f} ms)",
            }
        )

    ours_names = {r.tracker for r in results if r.ours}
    backends = [b for b in ("numba", "numpy") if any(n.endswith(f"[{b}]") for n in ours_names)]
    bt_names = [f"{t} [{b}]" for b in backends for t in ("utrack ByteTrack", "utrack UT-ByteTrack")]
    oc_names = [f"{t} [{b}]" for b in backends for t in ("utrack OC-SORT", "utrack UT-OC-SORT")]
    for ours in bt_names:
        add(
            f"{ours} N=50 >= 4x faster than trackers ByteTrack",
            ms(ours, 50),
            ms("trackers ByteTrack", 50),
            4.0,
            "trackers ByteTrack",
        )
        add(
            f"{ours} N=50 faster than boxmot C++ ByteTrack",
            ms(ours, 50),
            ms("boxmot-cpp ByteTrack", 50),
            1.0,
            "boxmot-cpp ByteTrack",
        )
        for n in (500, 1000):
            fp = fastest_peer(n, "bytetrack")
            add(
                f"{ours} N={n} >= 5x faster than the fastest ByteTrack peer",
                ms(ours, n),
                None if fp is None else fp[1],
                5.0,
                "a ByteTrack peer" if fp is None else fp[0],
            )
    for ours in oc_names:
        add(
            f"{ours} N=50 >= 4x faster than trackers OC-SORT",
            ms(ours, 50),
            ms("trackers OC-SORT", 50),
            4.0,
            "trackers OC-SORT",
        )
    imp_ms = imp.get("median_ms")
    if imp_ms is not None:
        out.append(
            {
                "target": "import utrack_core < 100 ms",
                "status": "met" if imp_ms < 100 else "missed",
                "detail": f"{imp_ms:.1f} ms with NumPy already imported; "
                f"{imp['total_with_numpy_ms']:.1f} ms including NumPy's own import",
            }
        )
    return out


def print_table(results: list[Result]) -> None:
    for n in sorted({r.n for r in results}):
        print(f"\nN = {n}")
        print(
            f"  {'tracker':26s} {'ms/frame':>10s} {'frames/s':>10s} {'vs same-algo peer':>18s}"
            f" {'vs any peer':>12s} {'cpu ms':>8s} {'median':>8s} {'reps':>5s}"
        )
        rows = sorted(
            (r for r in results if r.n == n), key=lambda r: (r.family, not r.ours, r.tracker)
        )
        for r in rows:
            if r.error:
                print(f"  {r.tracker:26s} failed: {r.error}")
                continue
            print(
                f"  {r.tracker:26s} {r.ms_per_frame:10.3f} {r.fps:10.1f} "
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
        for case in cases:
            try:
                with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                    warnings.simplefilter("ignore")
                    r = time_case(case, stream, warmup, repeats, args.budget)
                r.n = n
            except Exception as exc:  # a peer failing must not stop the run
                r = Result(
                    case.name,
                    case.family,
                    case.ours,
                    n,
                    math.nan,
                    math.nan,
                    0,
                    0,
                    error=f"{type(exc).__name__}: {exc}",
                )
            results.append(r)
            msg = (
                r.error
                or f"{r.ms_per_frame:9.3f} ms/frame  ({r.repeats} repeats, "
                f"{r.timed_frames} frames, warm-up {r.__dict__.get('warmup_used')}, "
                f"{r.mean_tracks:.0f} tracks out)"
            )
            print(f"  {case.name:26s} {msg}", flush=True)
        ours = [c for c in cases if c.ours]
        extras[str(n)] = {
            "detections_per_frame": n_dets,
            "detections_construction_ms": time_detections(stream, 3),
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
        (f"utrack {a} [{b}]", f"utrack UT-{a} [{b}]")
        for b in our_backends()
        for a in ("ByteTrack", "OC-SORT")
    ]:
        for n in ns:
            b = next((r for r in results if r.tracker == base and r.n == n), None)
            u = next((r for r in results if r.tracker == ut and r.n == n), None)
            if b and u and not (b.error or u.error):
                extra = u.ms_per_frame - b.ms_per_frame
                ut_cost.setdefault(ut, {})[str(n)] = extra
                print(
                    f"  {ut:22s} N={n:5d}: {u.ms_per_frame:8.3f} vs {b.ms_per_frame:8.3f} "
                    f"(+{extra:.3f} ms, x{u.ms_per_frame / b.ms_per_frame:.2f})"
                )

    print("\nDetections construction (caller's cost, ms/frame) and an empty frame (ms):")
    for n in ns:
        e = extras[str(n)]
        dc = e["detections_construction_ms"]
        empty = ", ".join(
            f"{k.removeprefix('utrack ')} {v:.3f}" for k, v in e["empty_frame_ms"].items()
        )
        print(
            f"  N={n:5d}: Detections {dc['without_covariances']:.3f} / with covariances "
            f"{dc['with_covariances']:.3f}; empty frame: {empty}"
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

    targets = check_targets(results, imp)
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
        "results": [r.__dict__ for r in results],
        "uncertainty_extra_ms": ut_cost,
        "per_n": extras,
        "profile_ms": profiles,
        "targets": targets,
    }
    csv_path = write_outputs(args.output, payload, results)
    print(f"\nwrote {args.output} and {csv_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

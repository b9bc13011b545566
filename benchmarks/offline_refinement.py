"""Offline refinement (``utrack track --offline``): each step, both trackers, baselines and
calibrated variants, with and without refinement.

  python benchmarks/offline_refinement.py [--data ../shared/data] [--output DIR]
      [--part reference|mot17|mot15|mot17-cmc|all] [--cache DIR]

``mot17``
    MOT17 half-val (val halves of the 7 train sequences) with leave-one-sequence-out
    covariances, as ``benchmarks/calibrated_variant.py --part mot17`` builds them; TrackEval
    ``MotChallenge2DBox`` half-val rules; output filter: minimum box area 100 px (the
    reference evaluators'), applied after refinement.
``reference``
    No tracking: on the official ByteTrack and OC-SORT outputs of ``shared/reference``
    (MOT17 half-val), (a) which identity switches stitching could mend at all, and (b) how
    many of the links ``stitch_tracks`` makes join the same person. Ground-truth
    pedestrians (class 1, conf 1) are matched to the output boxes per frame at IoU >= 0.5
    (optimal assignment, no distractor preprocessing); a switch is "disjoint" when the old
    id's output ends before the new id's starts. A link joins "the same person" when the
    earlier track's last box and the later one's first box match the same person; "unknown"
    when either matches none.
``mot15``
    MOT15 train (11 sequences, SORT's Faster R-CNN detections) with covariances from a model
    fitted on all of MOT17; MOT15 rules, no area filter. Nothing is chosen here. With
    ``--cache DIR`` the data set (``benchmarks/occlusion.py``'s builder) and the finished
    tracks are kept there and reused (``mot17``: the finished tracks).
``mot17-cmc``
    Issue #27's check of ``--offline`` on the camera-motion-compensated trackers: MOT17
    half-val as ``mot17``, every tracker given BoT-SORT's GMC files sliced to the val halves
    with the command line's 1 px dead-band (``utrack track --split second-half
    --camera-motion ../shared/data/MOT17/gmc``); no ``--offline``, then each step refined in
    image pixels and camera-aware (the same warps given to the refinement); how well the
    filled rows cover a ground-truth pedestrian (best IoU in their frame); and the switch
    anatomy of the finished tracks (as ``reference``). ``--cache DIR``: built data sets and
    finished tracks are kept there and reused (by ``benchmarks/occlusion.py``'s builder).

Every refinement setting is ``RefineConfig()``'s default (docs/offline.md says where each
comes from); nothing is tuned on these data. The tracker runs once per sequence; each row
then refines the same finished tracks. Deterministic (no randomness; seed not used).
"""

from __future__ import annotations

import argparse
import functools
import itertools
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table
from calibrated_variant import _mot15_data, _mot17_data

from utrack_core.eval import evaluate_mot_challenge
from utrack_core.io import iter_frames, read_detections, read_seqinfo, write_mot_results
from utrack_core.io.runner import build_tracker, track_frames
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.refine import ORIGIN_FILLED, RefineConfig, TrackResults, refine_tracks

COLUMNS = ["HOTA", "IDF1", "MOTA", "FP", "FN", "IDs"]
#: mot17-cmc: (row, steps, camera-aware) after the tracker's own row
CMC_ROWS: list[tuple[str, tuple[str, ...], bool]] = [
    (f"{name}{' (--offline)' if steps == ('smooth',) else ''}, {where}", steps, aware)
    for name, steps in (("smooth", ("smooth",)), ("stitch", ("stitch",)),
                        ("interpolate", ("interpolate",)))
    for where, aware in (("pixels", False), ("camera-aware", True))
]
STEP_ROWS: list[tuple[str, tuple[str, ...]]] = [
    ("no --offline", ()),
    ("stitch", ("stitch",)),
    ("interpolate", ("interpolate",)),
    ("smooth (--offline)", ("smooth",)),
    ("stitch,interpolate", ("stitch", "interpolate")),
    ("stitch,smooth", ("stitch", "smooth")),
]


def _record(label: str, row: str, ev: Any, width: int) -> dict[str, Any]:
    """Return one table row of scores (combined and per sequence), printed as it is made."""
    c = ev.combined
    rec = {"tracker": label, "steps": row, **{k: getattr(c, k) for k in COLUMNS},
           "sequences": {n: {k: getattr(v, k) for k in COLUMNS} for n, v in ev.sequences.items()}}
    print(f"  {label:24s} {row:{width}s} " + " ".join(
        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
        for k in COLUMNS), flush=True)
    return rec

def _trackers() -> list[tuple[str, Any]]:
    return [
        ("bytetrack", baseline("bytetrack")),
        ("ut-bytetrack calibrated", uncertaintytrack("bytetrack", variant="calibrated")),
        ("ocsort", baseline("ocsort")),
        ("ut-ocsort calibrated", uncertaintytrack("ocsort", variant="calibrated")),
    ]


def _finished(cfg: Any, dets: Path, n: int) -> TrackResults:
    pairs = iter_frames(read_detections(dets, frames=range(1, n + 1)), 1, n)
    return TrackResults.from_frames(track_frames(build_tracker(cfg), pairs))


def _area_filter(r: TrackResults, min_area: float) -> TrackResults:
    if min_area <= 0:
        return r
    wh = r.boxes[:, 2:] - r.boxes[:, :2]
    return r.take(wh[:, 0] * wh[:, 1] > min_area)


def _cache_name(label: str, cfg: Any) -> str:
    """Folder of a tracker's cached tracks: its label and a digest of its configuration and
    of the library's source, so neither a preset that changes (session 17's calibrated
    OC-SORT) nor a rule that changes under the same configuration (session 18's tentative
    tracks) is read from an older run."""
    import hashlib

    digest = hashlib.sha256(repr(cfg).encode() + _source_digest())
    return f"{label.replace(' ', '_')}_{digest.hexdigest()[:12]}"


@functools.cache
def _source_digest() -> bytes:
    """SHA-256 of the library's source files, read once per run."""
    import hashlib

    import utrack_core

    digest = hashlib.sha256()
    for src in sorted(Path(utrack_core.__file__).parent.rglob("*.py")):
        digest.update(src.read_bytes())
    return digest.digest()


def _cached(path: Path | None, build: Any) -> TrackResults:
    """`build()`'s finished tracks, kept in `path` (an ``.npz``) and reused when given."""
    import numpy as np

    if path is not None and path.is_file():
        with np.load(path) as z:
            return TrackResults.from_arrays(z["frames"], z["ids"], z["boxes"], scores=z["scores"],
                                            covariances=z["covariances"])
    res: TrackResults = build()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, frames=res.frames, ids=res.ids, boxes=res.boxes, scores=res.scores,
                 covariances=res.covariances)
    return res


def run_part(dets: Path, gt: Path, names: list[str], bench: str, min_area: float,
             config: RefineConfig, cache: Path | None = None) -> list[dict[str, Any]]:
    recs = []
    for label, cfg in _trackers():
        finished = {s: _cached(
            None if cache is None else cache / bench / _cache_name(label, cfg) / f"{s}.npz",
            lambda s=s, cfg=cfg: _finished(cfg, dets / f"{s}.txt",
                                           read_seqinfo(gt / s / "seqinfo.ini").seq_length))
            for s in names}
        for row, steps in STEP_ROWS:
            with tempfile.TemporaryDirectory() as tmp:
                for s, r in finished.items():
                    out = refine_tracks(r, steps=steps, config=config) if steps else r
                    write_mot_results(Path(tmp) / f"{s}.txt",
                                      _area_filter(out, min_area).to_frames())
                ev = evaluate_mot_challenge(gt, tmp, sequences=names, benchmark=bench)  # type: ignore[arg-type]
            recs.append(_record(label, row, ev, 32))
    return recs


def _person(res: TrackResults, truth: dict[int, Any], tid: int, last: bool) -> int:
    """Ground-truth person at a track's last (or first) box, -1 when none at IoU >= 0.5."""
    import numpy as np

    from utrack_core.boxes import box_iou

    rows = res.take(res.ids == tid)
    f = int(rows.frames.max() if last else rows.frames.min())
    gt = truth.get(f)
    if gt is None:
        return -1
    keep = (gt.labels == 1) & (gt.scores > 0)
    if not keep.any():
        return -1
    iou = box_iou(rows.boxes[rows.frames == f], gt.boxes[keep])[0]
    return int(gt.ids[keep][np.argmax(iou)]) if iou.max() >= 0.5 else -1


def _anatomy(res: TrackResults, truth: dict[int, Any], config: RefineConfig,
             kinds: dict[str, int], links: dict[str, int], camera_motion: Any = None) -> None:
    """Add one sequence's switch kinds and stitch links (see ``reference``) to the counts."""
    import numpy as np

    from utrack_core.boxes import box_iou
    from utrack_core.matching import linear_sum_assignment_numpy
    from utrack_core.refine import stitch_tracks

    first = {int(t): int(res.frames[res.ids == t].min()) for t in res.track_ids()}
    last = {int(t): int(res.frames[res.ids == t].max()) for t in res.track_ids()}
    prev: dict[int, int] = {}
    for f in sorted(truth):
        gt, sel = truth[f], res.frames == f
        keep = (gt.labels == 1) & (gt.scores > 0)
        if not keep.any() or not sel.any():
            continue
        iou = box_iou(gt.boxes[keep], res.boxes[sel])
        for a, b in zip(*linear_sum_assignment_numpy(-iou), strict=True):
            if iou[a, b] < 0.5:
                continue
            g, t = int(gt.ids[keep][a]), int(res.ids[sel][b])
            if g in prev and prev[g] != t:
                gap = first[t] - last[prev[g]]
                kind = ("overlapping" if gap < 1 else "disjoint, gap <= max_gap + 1"
                        if gap <= config.stitch_max_gap + 1 else "disjoint, longer gap")
                kinds[kind] += 1
            prev[g] = t
    out = stitch_tracks(res, config=config, camera_motion=camera_motion)
    for root in np.unique(out.ids):
        members = sorted(np.unique(res.ids[out.ids == root]).tolist(), key=first.get)
        for a, b in itertools.pairwise(members):
            pa, pb = _person(res, truth, a, True), _person(res, truth, b, False)
            key = "unknown" if -1 in (pa, pb) else (
                "same person" if pa == pb else "different people")
            links[key] += 1


def _new_counts() -> tuple[dict[str, int], dict[str, int]]:
    return ({"disjoint, gap <= max_gap + 1": 0, "disjoint, longer gap": 0, "overlapping": 0},
            {"same person": 0, "different people": 0, "unknown": 0})


def reference_part(ref: Path, config: RefineConfig) -> list[dict[str, Any]]:
    from utrack_core.io import read_mot_ground_truth, read_mot_results

    recs = []
    for variant in ("bytetrack_plain", "ocsort_plain"):
        kinds, links = _new_counts()
        for gt_dir in sorted(p for p in (ref / "gt_val_half").iterdir() if p.is_dir()):
            res = TrackResults.from_frames(read_mot_results(ref / variant / f"{gt_dir.name}.txt"))
            truth = dict(read_mot_ground_truth(gt_dir / "gt" / "gt.txt"))
            _anatomy(res, truth, config, kinds, links)
        rec = {"variant": variant, "switches": kinds, "links": links}
        print(f"  {variant}: switches {kinds}; stitch links {links}", flush=True)
        recs.append(rec)
    return recs


def _cmc_finished(cfg: Any, dets: Path, warps: Any, cache: Path) -> TrackResults:
    """The tracker's output over one sequence with camera-motion compensation (cached)."""
    from utrack_core.io.gmc import warp_into_frame

    def build() -> TrackResults:
        tracker = build_tracker(cfg)
        n = len(warps)
        pairs = ((f, tracker.update(d, camera_motion=warp_into_frame(warps, f)))
                 for f, d in iter_frames(read_detections(dets, frames=range(1, n + 1)), 1, n))
        return TrackResults.from_frames(pairs)

    return _cached(cache, build)


def _filled_on_truth(out: TrackResults, truth: dict[int, Any]) -> list[float]:
    """Best IoU of every filled row with a ground-truth pedestrian of its frame (0: none)."""
    import numpy as np

    from utrack_core.boxes import box_iou

    ious = []
    for i in np.flatnonzero(out.origin == ORIGIN_FILLED):
        gt = truth.get(int(out.frames[i]))
        keep = None if gt is None else (gt.labels == 1) & (gt.scores > 0)
        ious.append(float(box_iou(out.boxes[i : i + 1], gt.boxes[keep]).max())
                    if gt is not None and keep is not None and keep.any() else 0.0)
    return ious


def cmc_part(data: Path, cache: Path, config: RefineConfig) -> list[dict[str, Any]]:
    """MOT17 half-val with CMC: no --offline, each step in pixels and camera-aware, anatomy."""
    from occlusion import _mot17

    from utrack_core.camera_motion import MIN_WARP_SHIFT_PX, suppress_small_warps
    from utrack_core.io import read_mot_ground_truth
    from utrack_core.io.gmc import read_gmc

    ds = _mot17(data, cache)
    gt, names = ds["gt"], ds["names"]
    warps = {}
    for s in names:
        info = read_seqinfo(ds["info"] / s / "seqinfo.ini")
        warps[s] = suppress_small_warps(read_gmc(ds["gmc"] / f"GMC-{s}.txt"),  # CLI default
                                        float(info.im_width), float(info.im_height),
                                        MIN_WARP_SHIFT_PX)
    truth = {s: dict(read_mot_ground_truth(gt / s / "gt" / "gt.txt")) for s in names}
    recs: list[dict[str, Any]] = []
    for label, cfg in _trackers():
        dets = ds["cov"] if label.startswith("ut-") else ds["plain"]
        finished = {s: _cmc_finished(cfg, dets / f"{s}.txt", warps[s],
                                     cache / "cmcoff" / _cache_name(label, cfg) / f"{s}.npz")
                    for s in names}
        rows = [("no --offline", (), False), *CMC_ROWS]
        for row, steps, aware in rows:
            with tempfile.TemporaryDirectory() as tmp:
                for s, r in finished.items():
                    out = refine_tracks(r, steps=steps, config=config,
                                        camera_motion=warps[s] if aware else None) if steps else r
                    write_mot_results(Path(tmp) / f"{s}.txt", _area_filter(out, 100.0).to_frames())
                ev = evaluate_mot_challenge(gt, tmp, sequences=names, benchmark="MOT17")
            recs.append(_record(label, row, ev, 36))
        for steps, aware in itertools.product((("interpolate",), ("smooth",)), (False, True)):
            ious = [v for s in names for v in _filled_on_truth(refine_tracks(
                finished[s], steps=steps, config=config,
                camera_motion=warps[s] if aware else None), truth[s])]
            where = "camera-aware" if aware else "pixels"
            rec = {"tracker": label, "filled": f"{steps[0]}, {where}", "rows": len(ious),
                   "mean IoU": sum(ious) / max(len(ious), 1),
                   "IoU >= 0.5": sum(v >= 0.5 for v in ious) / max(len(ious), 1)}
            recs.append(rec)
            print(f"  {label}: filled rows ({rec['filled']}) {rec['rows']}, mean best IoU with "
                  f"the ground truth {rec['mean IoU']:.3f}, IoU >= 0.5: {rec['IoU >= 0.5']:.3f}",
                  flush=True)
        for aware in (False, True):
            kinds, links = _new_counts()
            for s in names:
                _anatomy(_area_filter(finished[s], 100.0), truth[s], config, kinds, links,
                         warps[s] if aware else None)
            rec = {"tracker": label, "anatomy": "camera-aware" if aware else "pixels",
                   "switches": kinds, "links": links}
            recs.append(rec)
            print(f"  {label}: switches {kinds}; stitch links ({rec['anatomy']}) {links}",
                  flush=True)
    return recs


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/logs/offline_refinement"))
    p.add_argument("--part", choices=["all", "reference", "mot17", "mot15", "mot17-cmc"],
                   default="mot17")
    p.add_argument("--cache", type=Path, default=None,
                   help="keep the built data (mot17-cmc, mot15) and finished tracks here and "
                   "reuse them")
    args = p.parse_args()
    env = environment()
    print_environment(env)
    print("command: python " + " ".join(sys.argv))
    config = RefineConfig()
    print(f"config: {config}")
    results: dict[str, Any] = {"environment": env, "command": sys.argv, "config": repr(config)}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if args.part in ("all", "reference"):
            print("\nshared/reference: switch anatomy and stitch links")
            results["reference"] = reference_part(args.data.parent / "reference", config)
        if args.part in ("all", "mot17"):
            print("\nMOT17 half-val, leave-one-sequence-out covariances, min box area 100")
            dets, gt, names = _mot17_data(args.data, tmp)
            results["mot17"] = run_part(dets, gt, names, "MOT17", 100.0, config, args.cache)
        if args.part in ("all", "mot15"):
            print("\nMOT15 train, covariances fitted on MOT17")
            if args.cache is None:
                dets, gt, names = _mot15_data(args.data, tmp)
            else:  # the same data set, built once (benchmarks/occlusion.py's cache)
                from occlusion import _mot15

                ds = _mot15(args.data, args.cache)
                dets, gt, names = ds["cov"], ds["gt"], ds["names"]
            results["mot15"] = run_part(dets, gt, names, "MOT15", 0.0, config, args.cache)
        if args.part in ("all", "mot17-cmc"):
            print("\nMOT17 half-val with CMC (GMC files, 1 px dead-band), LOO covariances")
            results["mot17-cmc"] = cmc_part(args.data, args.cache or tmp, config)
    for part in ("mot17", "mot15", "mot17-cmc"):
        if part in results:
            print(f"\n{part}")
            print(table(["tracker", "steps", *COLUMNS],
                        [[r["tracker"], r["steps"], *(r[k] for k in COLUMNS)]
                         for r in results[part] if "steps" in r]))
    args.output.mkdir(parents=True, exist_ok=True)
    save_json(args.output / f"{args.part}.json", results)


if __name__ == "__main__":
    main()

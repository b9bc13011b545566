"""Occlusion with the track's grown covariance (issue #27 part 2): each mechanism, alone and combined.

  python benchmarks/occlusion.py [--data ../shared/data] [--cache DIR] [--sets mot17,mot15,pets09]
                                 [--pets-detections FILE] [--settings off,refind,...]

Settings (``UncertaintyConfig`` fields, docs/occlusion.md), every value fixed a priori:
``refind`` ``refind_gate=CHI2_4DOF_95`` (the 95 % quantile of chi-square(4), 9.4877);
``hold-back`` ``birth_suppression_gate=CHI2_4DOF_95``; ``refind+hold-back``. The tracker
``UT-OC-SORT (calibrated)`` is the calibrated preset without its re-find stage, which it has
since session 17: its ``refind`` row is the preset (both gates with SORT's R there).
The rows ``freeze-size``, ``freeze-velocity``, ``damp-0.9`` and ``all`` (refind + hold-back
+ freeze-size) of docs/occlusion.md were measured with git 8f8ba98, whose
``UncertaintyConfig`` still had ``freeze_unobserved_size`` and
``unobserved_velocity_damping``; the rows ``refind-unique`` / ``refind-exclusive`` with git
ef81354, whose ``UncertaintyConfig`` had ``refind_mode="unique"`` / ``"exclusive"`` (only
unambiguous pairs). None of them paid, and the options were removed.

Sets, built as the existing benchmarks build them (their helpers are reused):

``mot17``   MOT17 half-val (val halves, TrackEval ``MotChallenge2DBox``, minimum box area
            100), YOLOX-X ablation detections, BoT-SORT's GMC files sliced to the val halves
            with the command line's 1 px dead-band (benchmarks/camera_motion.py); the
            calibrated rows use leave-one-sequence-out covariances
            (benchmarks/calibrated_variant.py). Identity-switch anatomy of every row
            (``calibrated_variant.switch_kinds``) and its re-finds (:func:`_refinds`).
``mot17-nocmc``  the same without camera motion: the data of issue #29's checks
            (benchmarks/birth_gate.py ``--part protocol``), with the switch anatomy.
``mot15``   MOT15 train, SORT's Faster R-CNN detections, covariance model fitted on all of
            MOT17 (``calibrated_variant._mot15_data``); no camera motion (no GMC files).
``mot15-indomain``  MOT15 with leave-one-sequence-out in-domain covariances
            (``calibrated_variant._mot15_indomain_data``); its baselines are ``mot15``'s.
``pets09``  PETS09-S2L1 second half with the ``pets09-person`` detector's own covariances
            (``--pets-detections``, the file benchmarks/pets09_pipeline.py writes); static
            camera, no camera motion (``self_calibration._pets09_data``).

Trackers: ByteTrack and OC-SORT baselines and their calibrated UncertaintyTrack presets.
Nothing is random (no seed is used). ``--cache``: the built data sets are kept there and
reused (they take most of the time on a small machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_run, table

from utrack_core.camera_motion import MIN_WARP_SHIFT_PX
from utrack_core.costs import CHI2_4DOF_95
from utrack_core.eval import evaluate_mot_challenge
from utrack_core.io import read_seqinfo
from utrack_core.io.runner import build_tracker, track_file
from utrack_core.presets import baseline, uncertaintytrack

COLUMNS = ["HOTA", "AssA", "IDF1", "MOTA", "IDs"]
SETTINGS: dict[str, dict[str, Any]] = {
    "off": {},
    "refind": {"refind_gate": CHI2_4DOF_95},
    "hold-back": {"birth_suppression_gate": CHI2_4DOF_95},
    "refind+hold-back": {"refind_gate": CHI2_4DOF_95, "birth_suppression_gate": CHI2_4DOF_95},
}
#: The switches of the issue: a person re-found by another id after going unmatched.
REFOUND_BY_OTHER = "after the person went unmatched"


def _trackers() -> list[tuple[str, Any, bool]]:
    """(label, config, uses the covariance detections)."""
    return [
        ("ByteTrack", baseline("bytetrack"), False),
        ("OC-SORT", baseline("ocsort"), False),
        ("UT-ByteTrack (calibrated)", uncertaintytrack("bytetrack", variant="calibrated"), True),
        # the calibrated OC-SORT preset without its re-find stage (since session 17 it has
        # it: its `refind` row is the preset)
        ("UT-OC-SORT (calibrated)", _with(uncertaintytrack("ocsort", variant="calibrated"),
                                          {"refind_gate": None}), True),
    ]


def _with(cfg: Any, fields: dict[str, Any]) -> Any:
    return dataclasses.replace(cfg, uncertainty=dataclasses.replace(cfg.uncertainty, **fields))


def _cached(root: Path, build: Any) -> Path:
    """Folder `root`, made by ``build(root)`` unless an earlier run finished it."""
    if not (root / "done").is_file():
        root.mkdir(parents=True, exist_ok=True)
        build(root)
        (root / "done").write_text("ok\n")
    return root


def _mot17(data: Path, cache: Path) -> dict[str, Any]:
    """Val-half gt, plain and LOO-covariance detections, sliced GMC files (cached)."""
    from calibrated_variant import _mot17_data
    from camera_motion import _sliced_gmc

    from utrack_core.eval.half_split import slice_mot_file

    mot = data / "MOT17"
    names = sorted(p.name for p in (mot / "train").iterdir() if p.name.startswith("MOT17"))

    def build(root: Path) -> None:
        _mot17_data(data, root / "loo")
        _sliced_gmc(mot / "gmc", mot / "train", names, root / "gmc_val")
        (root / "plain").mkdir()
        for seq in names:
            n = read_seqinfo(mot / "train" / seq / "seqinfo.ini").seq_length
            det = mot / "detections" / "yolox_x_ablation" / f"{seq.replace('-FRCNN', '-SDP')}.txt"
            slice_mot_file(det, root / "plain" / f"{seq}.txt", num_frames=n, split="second_half")

    root = _cached(cache / "mot17", build)
    return {"plain": root / "plain", "cov": root / "loo" / "dets17",
            "gt": root / "loo" / "gt_val_half", "names": names, "gmc": root / "gmc_val",
            "info": mot / "train", "min_area": 100.0, "bench": "MOT17"}


def _mot17_nocmc(data: Path, cache: Path) -> dict[str, Any]:
    """The set ``mot17`` without camera motion (issue #29's checks)."""
    return {**_mot17(data, cache), "gmc": None}


def _mot15(data: Path, cache: Path) -> dict[str, Any]:
    from calibrated_variant import _mot15_data

    root = _cached(cache / "mot15", lambda r: _mot15_data(data, r))
    gt = data / "MOT15" / "train"
    names = sorted(p.name for p in gt.iterdir() if (p / "seqinfo.ini").is_file())
    return {"plain": _plain(root / "dets15", root / "plain", names), "cov": root / "dets15", "gt": gt, "names": names, "gmc": None,
            "info": gt, "min_area": 0.0, "bench": "MOT15"}


def _pets09(dets_file: Path, cache: Path) -> dict[str, Any]:
    from self_calibration import _pets09_data

    root = _cached(cache / "pets09", lambda r: _pets09_data(dets_file, r))
    dets = root / "dets_pets09"
    return {"plain": _plain(dets, root / "plain", ["PETS09-S2L1"]), "cov": dets, "gt": root / "gt_pets09", "names": ["PETS09-S2L1"],
            "gmc": None, "info": root / "gt_pets09", "min_area": 0.0, "bench": "MOT15"}


def _plain(dets: Path, out: Path, names: list[str]) -> Path:
    """The detections of `dets` without covariances (what the baselines get), cached."""
    from utrack_core.io import read_detections, write_detections

    out.mkdir(exist_ok=True)
    for seq in names:
        if not (out / f"{seq}.txt").is_file():
            write_detections(out / f"{seq}.txt", read_detections(dets / f"{seq}.txt"),
                             covariances=False)
    return out


def _refinds(results: Path, gt: Path, names: list[str]) -> dict[str, int]:
    """Every output track's re-finds (absent for a frame or more, then back), by person.

    The ground-truth pedestrian of best IoU (>= 0.5) with the last box before the gap and
    with the first after it: ``same`` person, ``other`` person, or ``unlabelled`` (one of
    the two boxes covers nobody).
    """
    import numpy as np

    from utrack_core.io import read_mot_ground_truth

    out = dict.fromkeys(("same", "other", "unlabelled"), 0)
    for seq in names:
        truth = dict(read_mot_ground_truth(gt / seq / "gt" / "gt.txt"))
        rows = np.loadtxt(results / f"{seq}.txt", delimiter=",", ndmin=2)
        rows = rows[np.lexsort((rows[:, 0], rows[:, 1]))]  # by id, then frame
        back = (np.diff(rows[:, 1]) == 0) & (np.diff(rows[:, 0]) > 1)
        for i in np.flatnonzero(back):
            a, b = _person(truth, rows[i]), _person(truth, rows[i + 1])
            out["unlabelled" if min(a, b) < 0 else "same" if a == b else "other"] += 1
    return out


def _person(truth: dict[int, Any], row: Any) -> int:
    """The pedestrian id of best IoU >= 0.5 with the output `row` (MOT line), else -1."""
    import numpy as np

    from utrack_core.boxes import box_iou

    a = truth.get(int(row[0]))
    if a is None:
        return -1
    ped = (a.labels == 1) & (a.scores > 0)
    box = np.concatenate([row[2:4], row[2:4] + row[4:6]])[None]
    iou = box_iou(a.boxes[ped], box)[:, 0]
    return int(a.ids[ped][iou.argmax()]) if len(iou) and iou.max() >= 0.5 else -1


def _run_row(cfg: Any, dets: Path, ds: dict[str, Any], switches: bool,
             make: Any = build_tracker) -> dict[str, Any]:
    """Track every sequence of data set `ds` with `cfg`, score it, and (MOT17) count switches.

    `make(cfg)` builds each sequence's tracker (benchmarks/association_cues.py passes
    trackers with another association rule).
    """
    from calibrated_variant import switch_kinds

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for seq in ds["names"]:
            info = read_seqinfo(ds["info"] / seq / "seqinfo.ini")
            n = read_seqinfo(ds["gt"] / seq / "seqinfo.ini").seq_length
            cam = None if ds["gmc"] is None else ds["gmc"] / f"GMC-{seq}.txt"
            track_file(make(cfg), dets / f"{seq}.txt", out / f"{seq}.txt",
                       first_frame=1, last_frame=n, min_box_area=ds["min_area"],
                       camera_motion=cam, camera_motion_min_shift=MIN_WARP_SHIFT_PX,
                       image_size=(float(info.im_width), float(info.im_height)))
        ev = evaluate_mot_challenge(ds["gt"], out, sequences=ds["names"], benchmark=ds["bench"])
        kinds = switch_kinds(out, ds["gt"], ds["names"]) if switches else {}
        refinds = _refinds(out, ds["gt"], ds["names"]) if switches else {}
    c = ev.combined
    rec: dict[str, Any] = {k: getattr(c, k) for k in COLUMNS}
    if switches:
        rec["switches"] = sum(kinds.values())
        rec["after unmatched"] = sum(v for k, v in kinds.items() if k.startswith(REFOUND_BY_OTHER))
        rec["kinds"] = kinds
        rec["refinds"] = refinds
    rec["sequences"] = {n: {k: getattr(s, k) for k in COLUMNS} for n, s in ev.sequences.items()}
    rec["evaluation"] = ev  # (for paired bootstraps; not written to the JSON)
    return rec


def _mot15_indomain(data: Path, cache: Path) -> dict[str, Any]:
    """The set ``mot15`` with leave-one-sequence-out in-domain covariances (cached)."""
    from calibrated_variant import _mot15_indomain_data

    root = _cached(cache / "mot15in", lambda r: _mot15_indomain_data(data, r))
    return {**_mot15(data, cache), "cov": root / "dets15_indomain"}


def parser(doc: str, output: str, sets: str, settings: list[str]) -> argparse.ArgumentParser:
    """The command line this script shares with benchmarks/association_cues.py."""
    p = argparse.ArgumentParser(description=doc,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path(output))
    p.add_argument("--cache", type=Path, default=None, help="keep the built data sets here")
    p.add_argument("--sets", default=sets, help="comma-separated, of: " + ", ".join(DATA_SETS))
    p.add_argument("--settings", default=",".join(settings))
    p.add_argument("--trackers", default="all", help="comma-separated labels, or all")
    p.add_argument("--pets-detections", type=Path, default=None,
                   help="the pets09-person detection file of frames 399-795 (set pets09)")
    return p


#: The data sets by name: each a function of (args, cache folder).
DATA_SETS: dict[str, Any] = {
    "mot17": lambda a, c: _mot17(a.data, c),
    "mot17-nocmc": lambda a, c: _mot17_nocmc(a.data, c),
    "mot15": lambda a, c: _mot15(a.data, c),
    "mot15-indomain": lambda a, c: _mot15_indomain(a.data, c),
    "pets09": lambda a, c: _pets09(a.pets_detections, c),
}


def bad_arguments(args: argparse.Namespace, settings: list[str]) -> str | None:
    """The command line's mistake in one line, or None."""
    unknown = [s for s in args.sets.split(",") if s not in DATA_SETS]
    if unknown:
        return f"--sets: unknown {unknown}; choose from {list(DATA_SETS)}"
    unknown = [s for s in args.settings.split(",") if s not in settings]
    if unknown:
        return f"--settings: unknown {unknown}; choose from {settings}"
    if "pets09" in args.sets.split(",") and args.pets_detections is None:
        return ("--sets pets09 needs --pets-detections FILE (benchmarks/pets09_pipeline.py "
                "writes it)")
    return None


def begin(script: str, argv: list[str] | None, args: argparse.Namespace,
          extra: str = "") -> tuple[dict[str, Any], float]:
    """Print the environment and the exact command; return the environment and the start."""
    env = environment()
    print_environment(env)
    # print_environment printed the process's command line; a call from Python names its own
    called = "" if argv is None else f"; called with {' '.join(argv)}"
    print(f"# run: benchmarks/{script}{called}; no randomness; data {args.data}{extra}")
    return env, time.perf_counter()


def main(argv: list[str] | None = None) -> int:
    args = parser(__doc__ or "", "benchmarks/results/occlusion", "mot17,mot15,pets09",
                  list(SETTINGS)).parse_args(argv)
    mistake = bad_arguments(args, list(SETTINGS))
    if mistake:
        print(mistake, file=sys.stderr)
        return 2
    sets = args.sets.split(",")
    env, start = begin("occlusion.py", argv, args, f"; CHI2_4DOF_95 {CHI2_4DOF_95}")
    records = []
    with tempfile.TemporaryDirectory() as tmp_s:
        cache = args.cache or Path(tmp_s)
        for name in sets:
            ds = DATA_SETS[name](args, cache)
            for label, cfg, cov in _trackers():
                if args.trackers != "all" and label not in args.trackers.split(","):
                    continue
                if name == "mot15-indomain" and not cov:
                    continue  # no covariances: the baseline rows of mot15
                for setting in args.settings.split(","):
                    rec = {"set": name, "tracker": label, "setting": setting,
                           **_run_row(_with(cfg, SETTINGS[setting]),
                                      ds["cov"] if cov else ds["plain"], ds,
                                      name.startswith("mot17"))}
                    rec.pop("evaluation")
                    records.append(rec)
                    extra = (f" switches {rec['switches']} after-unmatched "
                             f"{rec['after unmatched']} re-finds {rec['refinds']}"
                             if "switches" in rec else "")
                    print(f"  {name:6s} {label:26s} {setting:17s} " + " ".join(
                        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                        for k in COLUMNS) + extra, flush=True)
    header = ["set", "tracker", "setting", *COLUMNS, "switches", "after unmatched"]
    rows = [[r["set"], r["tracker"], r["setting"], *[r[k] for k in COLUMNS],
             r.get("switches", ""), r.get("after unmatched", "")] for r in records]
    print(table(header, rows))
    save_run(args.output / "occlusion.json", env, start, settings=SETTINGS, rows=records)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

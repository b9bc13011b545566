"""UncertaintyTrack ablation (paper Table V) and baseline comparison (Table I).

Runs, on any dataset whose detection files carry covariances, the cumulative component
rows for ByteTrack and OC-SORT:

  baseline -> + KF covariance -> + ellipse filter -> + relaxation -> + greedy (= UncertaintyTrack)

scores every row with TrackEval and prints/saves the tables with the exact configuration.

  python benchmarks/ablation.py --detections DIR --gt DIR [--output DIR] [--released]
      [--workers N | --ray ADDRESS]

DIR of detections: one ``<seq>.txt`` per sequence (utrack-detections with covariances,
frames numbered like the gt). DIR of gt: ``<seq>/gt/gt.txt`` + ``<seq>/seqinfo.ini``.
benchmarks/mot17_table1.py builds such a dataset from the MOT17 files and calls this.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import environment, print_environment, save_csv, save_json, table

from utrack_core.config import UncertaintyConfig, config_to_dict
from utrack_core.costs import CHI2_4DOF_95
from utrack_core.io.runner import track_sequence
from utrack_core.parallel import ParallelConfig, Task, run_tasks
from utrack_core.presets import baseline, uncertaintytrack

COLUMNS = ["MOTA", "IDF1", "HOTA", "FP", "FN", "IDs"]
#: The paper's Table I rows (MOT17 val half, no interpolation), for side-by-side printing.
PAPER_TABLE1 = {
    "bytetrack": {"MOTA": 76.0, "IDF1": 76.9, "HOTA": 66.7, "IDs": 1231},
    "ut-bytetrack": {"MOTA": 76.6, "IDF1": 78.0, "HOTA": 67.2, "IDs": 767},
    "ocsort": {"MOTA": 74.0, "IDF1": 77.6, "HOTA": 67.0, "IDs": 2946},
    "ut-ocsort": {"MOTA": 75.8, "IDF1": 78.9, "HOTA": 67.5, "IDs": 1322},
}


def ablation_configs(
    tracker: str, dataset: str = "mot17", *, released: bool = False, extra: bool = True
) -> list[tuple[str, Any]]:
    """The cumulative rows (label, config) of Table V, plus optional analysis variants."""
    full = uncertaintytrack(tracker, dataset, released=released)
    u = full.uncertainty
    base = baseline(tracker, dataset)
    off = UncertaintyConfig()
    steps = [
        ("baseline", off),
        ("+ KF covariance", dataclasses.replace(off, measurement_noise=u.measurement_noise)),
        (
            "+ ellipse filter",
            dataclasses.replace(
                off,
                measurement_noise=u.measurement_noise,
                ellipse_filter=True,
                tau1=u.tau1,
                tau2=u.tau2,
                ellipse_rule=u.ellipse_rule,
            ),
        ),
        ("+ relaxation", dataclasses.replace(u, greedy_matching=False)),
        ("+ greedy (UncertaintyTrack)", u),
    ]
    rows = [(label, dataclasses.replace(base, uncertainty=unc)) for label, unc in steps]
    if extra:
        rows += [
            (
                "UT without KF covariance",
                dataclasses.replace(
                    base, uncertainty=dataclasses.replace(u, measurement_noise="fixed")
                ),
            ),
            (
                "UT with axis-aligned ellipse rule",
                dataclasses.replace(
                    base, uncertainty=dataclasses.replace(u, ellipse_rule="axis_aligned")
                ),
            ),
            (
                "UT without ellipse filter",
                dataclasses.replace(base, uncertainty=dataclasses.replace(u, ellipse_filter=False)),
            ),
            (
                "KF covariance + Mahalanobis gate",
                dataclasses.replace(
                    base,
                    uncertainty=dataclasses.replace(
                        off, measurement_noise=u.measurement_noise, mahalanobis_gate=CHI2_4DOF_95
                    ),
                ),
            ),
        ]
    return rows


def run_rows(
    rows: list[tuple[str, Any]],
    detections: Path,
    gt: Path,
    out: Path,
    sequences: list[str],
    parallel: ParallelConfig | None = None,
) -> list[dict[str, Any]]:
    """Track and score every row; return one record per row.

    Every (row, sequence) pair is one task of ``utrack_core.parallel.run_tasks``, so
    ``parallel`` spreads the whole table over local workers or Ray; the files, and so the
    scores, are the same as a serial run's. ``tracking_seconds`` sums the per-sequence
    tracking times (reading and writing included), comparable across the modes.
    """
    from utrack_core.eval import evaluate_mot_challenge

    tasks = []
    for i, (_label, cfg) in enumerate(rows):
        res_dir = out / f"row{i}"
        res_dir.mkdir(parents=True, exist_ok=True)
        for seq in sequences:
            files = (cfg, detections / f"{seq}.txt", res_dir / f"{seq}.txt")
            tasks.append(Task(f"row{i}/{seq}", files, {"last_frame": _length(gt / seq)}))
    done = {r.name: r for r in run_tasks(track_sequence, tasks, config=parallel)}
    failed = [f"{r.name}: {r.error}" for r in done.values() if not r.ok]
    if failed:
        raise SystemExit("tracking failed:\n  " + "\n  ".join(failed))
    records = []
    for i, (label, cfg) in enumerate(rows):
        runs = [done[f"row{i}/{seq}"].value for seq in sequences]
        frames = sum(r.frames for r in runs)
        seconds = sum(r.seconds for r in runs)
        ev = evaluate_mot_challenge(gt, out / f"row{i}", sequences=sequences, parallel=parallel)
        c = ev.combined
        rec = {
            "label": label,
            "config": config_to_dict(cfg),
            "frames": frames,
            "tracking_seconds": seconds,
            **{k: getattr(c, k) for k in COLUMNS},
            "per_sequence": {
                s: {k: getattr(v, k) for k in COLUMNS} for s, v in ev.sequences.items()
            },
        }
        records.append(rec)
        print(
            f"  {label:36s} MOTA {c.MOTA:6.2f} IDF1 {c.IDF1:6.2f} HOTA {c.HOTA:6.2f} "
            f"FP {c.FP:6d} FN {c.FN:6d} IDs {c.IDs:5d}  ({frames / seconds:.0f} frames/s)",
            flush=True,
        )
    return records


def add_parallel_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="run on Ray (local, auto, host:port)")


def parallel_from(args: argparse.Namespace) -> ParallelConfig:
    workers = None if args.ray and args.workers == 1 else args.workers
    return ParallelConfig(workers=workers, ray_address=args.ray)


def _length(seq_dir: Path) -> int:
    from utrack_core.io import read_seqinfo

    return read_seqinfo(seq_dir / "seqinfo.ini").seq_length


def report(
    results: dict[str, list[dict[str, Any]]], out: Path, meta: dict[str, Any], *, paper: bool
) -> None:
    """Print Table I and Table V and save them as JSON and CSV."""
    t1_rows = []
    for tracker, recs in results.items():
        base, full = recs[0], recs[4]
        for name, rec in ((tracker, base), (f"ut-{tracker}", full)):
            rel = (
                ""
                if rec is base
                else f"{100 * (rec['IDs'] - base['IDs']) / max(base['IDs'], 1):+.1f}%"
            )
            t1_rows.append([f"ours {name}", *[rec[k] for k in COLUMNS], rel])
            if paper:
                p = PAPER_TABLE1[name]
                prel = (
                    ""
                    if rec is base
                    else f"{100 * (p['IDs'] - PAPER_TABLE1[tracker]['IDs']) / PAPER_TABLE1[tracker]['IDs']:+.1f}%"
                )
                t1_rows.append(
                    [f"paper {name}", p["MOTA"], p["IDF1"], p["HOTA"], "-", "-", p["IDs"], prel]
                )
    header = ["Table I", *COLUMNS, "IDs %"]
    print("\n" + table(header, t1_rows))
    t5_rows = []
    for tracker, recs in results.items():
        for rec in recs:
            t5_rows.append([tracker, rec["label"], *[rec[k] for k in COLUMNS]])
    print("\n" + table(["tracker", "Table V row", *COLUMNS], t5_rows))
    save_csv(out / "table1.csv", header, t1_rows)
    save_csv(out / "table5.csv", ["tracker", "row", *COLUMNS], t5_rows)
    save_json(out / "results.json", {"meta": meta, "results": results})
    print(f"\nsaved {out / 'results.json'}, table1.csv, table5.csv")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--detections", type=Path, required=True)
    p.add_argument("--gt", type=Path, required=True)
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/ablation"))
    p.add_argument(
        "--trackers", nargs="+", default=["bytetrack", "ocsort"], choices=["bytetrack", "ocsort"]
    )
    p.add_argument("--dataset", choices=["mot17", "bdd100k"], default="mot17")
    p.add_argument("--released", action="store_true")
    p.add_argument("--no-extra", action="store_true", help="only the cumulative Table V rows")
    add_parallel_options(p)
    args = p.parse_args(argv)
    parallel = parallel_from(args)
    env = environment()
    print_environment(env)
    seqs = sorted(d.name for d in args.gt.iterdir() if (d / "seqinfo.ini").is_file())
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for tracker in args.trackers:
            print(f"{tracker}:")
            rows = ablation_configs(
                tracker, args.dataset, released=args.released, extra=not args.no_extra
            )
            results[tracker] = run_rows(
                rows, args.detections, args.gt, Path(tmp) / tracker, seqs, parallel
            )
    report(
        results,
        args.output,
        {
            "environment": env,
            "sequences": seqs,
            "detections": str(args.detections),
            "gt": str(args.gt),
            "released": args.released,
            "parallel": {"workers": parallel.workers, "ray": parallel.ray_address},
            "thresholds_tuned": "none: the paper's tau1/tau2 are used as published",
        },
        paper=args.dataset == "mot17",
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Real covariances for real detections: the paper's MOT17 comparison (Table I and V).

1. Learn box covariances for the YOLOX-X ablation detections with ``utrack calibrate``'s
   model, under two protocols, and score them on every val half (NLL, Energy Score, 95 %
   corner coverage) against two baselines fitted on the same data (a constant covariance,
   a covariance proportional to box size):
     (1) fit on the MOT17 first halves (the detector's own training frames) -> val halves;
     (2) leave one sequence out: fit on the val halves of the other six -> its val half.
2. With the protocol (2) covariances, run ByteTrack vs UncertaintyTrack-ByteTrack and
   OC-SORT vs UncertaintyTrack-OC-SORT on MOT17 half-val, plus the component ablation, and
   print the paper's Table I columns next to the paper's rows.

  python benchmarks/mot17_table1.py [--data ../shared/data/MOT17] [--output DIR] [--quick]
      [--workers N | --ray ADDRESS]

No threshold is tuned: tau1/tau2 and every tracker setting are the published values, so no
number here is fitted on the sequence it is reported for (the covariance model of a
sequence never sees that sequence).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_csv, save_json, table
from ablation import (
    COLUMNS,
    ablation_configs,
    add_parallel_options,
    parallel_from,
    report,
    run_rows,
)

from utrack_core.calibration import (
    ConstantCovarianceModel,
    MatchedDetections,
    SizeProportionalModel,
    apply_model,
    collect_matches,
    evaluate_model,
    find_sequences,
    fit_model,
    split_frames,
)
from utrack_core.eval import write_half_split_gt
from utrack_core.io import read_seqinfo
from utrack_core.parallel import ParallelConfig

SEED = 0


def fit_three(data: MatchedDetections) -> dict[str, object]:
    return {
        "learned": fit_model(data.features, data.errors, data.boxes),
        "constant": ConstantCovarianceModel.fit(data.errors),
        "size-proportional": SizeProportionalModel.fit(data.errors, data.boxes),
    }


#: (ellipse_rule, tau2) candidates of the leave-one-out choice (tau1 stays the paper's).
TUNE_GRID = [(rule, tau2) for rule in ("paper", "axis_aligned") for tau2 in (0.3, 0.5, 0.8)]


def tune_loo(tracker: str, cov_dir: Path, gt: Path, out: Path, names: list[str],
             parallel: ParallelConfig | None = None) -> dict:
    """Run the grid on every sequence, choose per held-out sequence from the other six."""
    import dataclasses

    from utrack_core.eval import evaluate_mot_challenge
    from utrack_core.io.runner import track_sequence
    from utrack_core.parallel import Task, run_tasks
    from utrack_core.presets import uncertaintytrack

    full = uncertaintytrack(tracker, "mot17")
    per_seq: dict[tuple[str, float], dict] = {}
    tasks = []
    for rule, tau2 in TUNE_GRID:
        cfg = dataclasses.replace(full, uncertainty=dataclasses.replace(full.uncertainty, ellipse_rule=rule, tau2=tau2))
        d = out / f"{rule}_{tau2}"
        d.mkdir(parents=True, exist_ok=True)
        for seq in names:
            last = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
            tasks.append(Task(f"{rule}_{tau2}/{seq}", (cfg, cov_dir / f"{seq}.txt", d / f"{seq}.txt"),
                              {"last_frame": last}))
    failed = [f"{r.name}: {r.error}" for r in run_tasks(track_sequence, tasks, config=parallel) if not r.ok]
    if failed:
        raise SystemExit("tracking failed:\n  " + "\n  ".join(failed))
    for rule, tau2 in TUNE_GRID:
        ev = evaluate_mot_challenge(gt, out / f"{rule}_{tau2}", sequences=names, parallel=parallel)
        per_seq[(rule, tau2)] = {n: ev.sequences[n] for n in names}

    def objective(key: tuple[str, float], held_out: str) -> float:
        s = [per_seq[key][n] for n in names if n != held_out]
        gt_dets = sum(x.GT_Dets for x in s)
        mota = 1 - sum(x.FN + x.FP + x.IDs for x in s) / max(gt_dets, 1)
        idtp = sum(x.IDTP for x in s)
        idf1 = 2 * idtp / max(2 * idtp + sum(x.IDFP + x.IDFN for x in s), 1)
        return mota + idf1

    chosen = {}
    final = out / "chosen"
    final.mkdir(parents=True, exist_ok=True)
    for n in names:
        best = max(TUNE_GRID, key=lambda k: objective(k, n))
        chosen[n] = f"{best[0]} tau2={best[1]}"
        src = out / f"{best[0]}_{best[1]}" / f"{n}.txt"
        (final / f"{n}.txt").write_bytes(src.read_bytes())
    ev = evaluate_mot_challenge(gt, final, sequences=names)
    c = ev.combined
    scores = {k: getattr(c, k) for k in COLUMNS}
    print(f"  LOO-tuned ut-{tracker}: " + " ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}"
                                              for k, v in scores.items()))
    return {"chosen": chosen, "scores": scores}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--data", type=Path, default=SHARED / "data" / "MOT17")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/mot17_table1"))
    p.add_argument("--quick", action="store_true", help="3 sequences, cumulative rows only")
    p.add_argument("--samples", type=int, default=100, help="Energy Score draws per detection")
    p.add_argument("--no-tune", action="store_true", help="skip the leave-one-out threshold choice")
    add_parallel_options(p)
    args = p.parse_args(argv)
    parallel = parallel_from(args)
    start = time.perf_counter()
    env = environment()
    print_environment(env)
    dets_dir = args.data / "detections" / "yolox_x_ablation"
    train = args.data / "train"
    if not dets_dir.is_dir() or not train.is_dir():
        print(f"needs {dets_dir} and {train}", file=sys.stderr)
        return 1
    sources = find_sequences(dets_dir, train)
    if args.quick:
        sources = sources[:3]
    names = [s.name for s in sources]
    print(f"# data: {dets_dir} + {train}; sequences {names}; seed {SEED}")
    first = {s.name: collect_matches(s, split_frames(s.gt_dir, "first_half")) for s in sources}
    second = {s.name: collect_matches(s, split_frames(s.gt_dir, "second_half")) for s in sources}

    # ---- probabilistic quality, both protocols
    quality_rows = []
    quality = {}
    proto1 = fit_three(MatchedDetections.concatenate(list(first.values())))
    loo_models = {}
    for name in names:
        loo_models[name] = fit_three(
            MatchedDetections.concatenate([second[n] for n in names if n != name])
        )
    for protocol, models_for in (
        ("(1) first halves", lambda n: proto1),
        ("(2) leave one out", lambda n: loo_models[n]),
    ):
        for name in names:
            for kind, model in models_for(name).items():
                q = evaluate_model(
                    model, second[name], rng=np.random.default_rng(SEED), num_samples=args.samples
                )
                quality[(protocol, name, kind)] = q
                quality_rows.append(
                    [
                        protocol,
                        name,
                        kind,
                        q.num_matched,
                        q.nll,
                        q.energy_score,
                        100 * q.coverage.corner_rate,
                    ]
                )
    header = ["protocol", "val half", "model", "matched", "NLL", "ES", "cov95 %"]
    print(
        "\nProbabilistic quality of the covariances on the val halves (lower NLL/ES is better;"
        " coverage should be 95 %)"
    )
    print(table(header, quality_rows))
    verdict = []
    for protocol in ("(1) first halves", "(2) leave one out"):
        wins = sum(
            quality[(protocol, n, "learned")].nll
            < min(
                quality[(protocol, n, "constant")].nll,
                quality[(protocol, n, "size-proportional")].nll,
            )
            for n in names
        )
        verdict.append(
            f"{protocol}: learned NLL beats both baselines on {wins}/{len(names)} val halves"
        )

    # overconfidence of protocol (1): compare relative error std on first vs second halves
    def rel_std(m: MatchedDetections) -> np.ndarray:
        s = np.stack([m.boxes[:, 2] - m.boxes[:, 0], m.boxes[:, 3] - m.boxes[:, 1]] * 2, axis=1)
        return (m.errors / s).std(axis=0)

    growth = [float(np.mean(rel_std(second[n]) / rel_std(first[n]) - 1)) for n in names]
    verdict.append(
        "relative corner-error std, val vs first half: "
        + ", ".join(f"{n[6:8]} {100 * g:+.0f}%" for n, g in zip(names, growth, strict=True))
    )
    print("\n" + "\n".join(verdict))
    save_csv(args.output / "calibration_quality.csv", header, quality_rows)

    # ---- tracking with protocol (2) covariances
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        gt = tmp_path / "gt_val_half"
        write_half_split_gt(train, gt, split="second_half", sequences=names)
        cov_dir = tmp_path / "dets"
        cov_dir.mkdir()
        for s in sources:
            info = read_seqinfo(s.gt_dir / "seqinfo.ini")
            frames = split_frames(s.gt_dir, "second_half")
            renumbered = tmp_path / f"{s.name}.raw.txt"
            # val-half frames renumbered from 1, as the half-val ground truth
            from utrack_core.eval import slice_mot_file

            slice_mot_file(
                s.detections, renumbered, num_frames=info.seq_length, split="second_half"
            )
            apply_model(
                loo_models[s.name]["learned"],
                renumbered,
                cov_dir / f"{s.name}.txt",
                (float(info.im_width), float(info.im_height)),
                min_score=0.1,
            )
            del frames
        results = {}
        tuned = {}
        for tracker in ("bytetrack", "ocsort"):
            print(f"\n{tracker} (protocol (2) covariances):")
            rows = ablation_configs(tracker, "mot17", extra=not args.quick)
            results[tracker] = run_rows(rows, cov_dir, gt, tmp_path / "res" / tracker, names, parallel)
            if not args.no_tune:
                print(f"{tracker}: leave-one-sequence-out choice of the ellipse rule and tau2")
                tuned[tracker] = tune_loo(tracker, cov_dir, gt, tmp_path / "tune" / tracker, names, parallel)
    meta = {
        "environment": env,
        "sequences": names,
        "seed": SEED,
        "covariances": "protocol (2) leave-one-out",
        "thresholds_tuned": "none: paper tau1/tau2 and official tracker settings",
        "verdict": verdict,
        "seconds": time.perf_counter() - start,
    }
    meta["tuning"] = {
        "protocol": "for each sequence, the (ellipse_rule, tau2) maximising MOTA + IDF1 pooled over the "
        "OTHER six val halves; that sequence is then tracked with it",
        "grid": [list(g) for g in TUNE_GRID],
        "chosen": {t: v["chosen"] for t, v in tuned.items()},
    }
    report(results, args.output, meta, paper=True)
    if tuned:
        rows_t = []
        for tracker, v in tuned.items():
            base = results[tracker][0]
            rec = v["scores"]
            rel = f"{100 * (rec['IDs'] - base['IDs']) / max(base['IDs'], 1):+.1f}%"
            rows_t.append([f"ours {tracker}", *[base[k] for k in COLUMNS], ""])
            rows_t.append([f"ours ut-{tracker} (LOO-tuned)", *[rec[k] for k in COLUMNS], rel])
        print("\nTable I with leave-one-sequence-out thresholds (no sequence sees its own numbers)")
        print(table(["Table I (tuned)", *COLUMNS, "IDs %"], rows_t))
        for tracker, v in tuned.items():
            print(f"  {tracker} choices: " + ", ".join(f"{n[6:8]}: {c}" for n, c in v["chosen"].items()))
        save_csv(args.output / "table1_tuned.csv", ["Table I (tuned)", *COLUMNS, "IDs %"], rows_t)
        save_json(args.output / "tuning.json", tuned)
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

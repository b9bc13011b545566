"""Births that survive crowds (issue #29 part 3): what the birth gate refuses, and an
occlusion-aware gate (``uncertainty.birth_occlusion_exempt``).

  python benchmarks/birth_gate.py [--part anatomy|protocol|gates|all] [--cache DIR]
      [--pets09-detections FILE] [--workers 2] [--in-sequence]

Parts (``--part``):

``anatomy``
    On MOT17-04 (val half, leave-one-sequence-out covariances, as
    benchmarks/calibrated_variant.py) and MOT15's most crowded sequences (picked by
    ground-truth pedestrians per frame; the ranking is printed), in-domain covariances:
    every detection the calibrated preset's birth gate holds back is sorted as *false*
    (IoU < 0.5 with every ground-truth person), *duplicate* (its person is already covered
    by an output box, IoU >= 0.5) or *held back* (a real person without a track this
    frame), by its largest overlap share with another detection or a track's prediction
    (intersection over its own area, the quantity ``birth_occlusion_exempt`` thresholds),
    by truncation at the image border (within 1 % of the width/height) and by score; then
    the identity-switch anatomy of those sequences (calibrated_variant's CLEAR sorting).
``protocol``
    The checks of issue #29 for both trackers, each row against its own baseline:
    baseline, its NSA control (``measurement_noise="nsa"``), the calibrated preset and the
    preset with ``birth_occlusion_exempt`` 0.25 / 0.5; for ByteTrack also the preset
    without its birth gate and with the detector's R as given (``covariance_scale="fixed"``,
    the preset before session 19, which guards the scale); for OC-SORT also the
    preset's parts apart: without its re-find stage (``refind_gate``), without its tentative
    births (``birth_persistence=None``: an uncertain detection held back for as long as it
    stays uncertain), the gate alone (the preset before session 16), and with
    docs/occlusion.md's birth hold-back added (``birth_suppression_gate``, chi-square(4)
    95 %, with the preset's ``gate_noise``). On MOT17 half-val (LOO covariances), MOT15 with the
    MOT17 model, MOT15 in domain and PETS09-S2L1's second half (``--pets09-detections``:
    the ``pets09-person`` file of benchmarks/pets09_pipeline.py; the set is skipped
    without it). 0.5 ("half the box hidden") is the exemption fixed before the run; 0.25
    shows the sensitivity. Two transfer sets without labels follow (session 19; not checks
    of the issue, scored as the MOT15 sets): MOT17 half-val with a model fitted on all of
    MOT15 train (Faster R-CNN boxes: the model is too cautious for YOLOX-X's), and
    PETS09-S2L1's second half with the model fitted on all of MOT17 in place of the
    ``pets09-person`` detector's own covariances (with ``--pets09-detections``).
``gates``
    The calibrated OC-SORT preset with its birth gate at each ``birth_max_uncertainty`` of
    :data:`GATES`, with and without ``birth_persistence`` (OC-SORT's ``min_hits``), against
    the baseline, on every set (with ``--in-sequence``: on the in-sequence sets).
``--in-sequence``
    Instead of the other sets: MOT17's val halves and MOT15's second halves, each
    sequence's covariance model fitted on its *own* first half (its ground truth) and
    applied to its second half: the protocol of issue #29's held-out crowded sequence.

Detections with covariances are built once into ``--cache`` (default: a temporary folder)
and reused. Nothing is random; no seed is needed.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import calibrated_variant as cv
import numpy as np
from _bench import SHARED, environment, print_environment, table

from utrack_core.calibration import collect_matches, find_sequences, split_frames
from utrack_core.config import UncertaintyConfig
from utrack_core.costs import CHI2_4DOF_95
from utrack_core.eval import write_half_split_gt
from utrack_core.io import read_seqinfo
from utrack_core.presets import baseline, uncertaintytrack

#: Values of ``birth_occlusion_exempt`` measured; 0.5 is the candidate.
EXEMPT = (0.25, 0.5)
CANDIDATE = 0.5
COLUMNS = cv.COLUMNS


def _cached(cache: Path, name: str, build: Any) -> tuple[Path, Path, list[str]]:
    """``build(folder)`` once into ``cache / name``; later calls reuse what it wrote."""
    folder = cache / name
    done = folder / "paths.txt"
    if not done.is_file():
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        dets, gt, names = build(folder)
        done.write_text(f"{dets}\n{gt}\n{','.join(names)}\n", encoding="utf-8")
    d, g, n = done.read_text(encoding="utf-8").splitlines()
    return Path(d), Path(g), n.split(",")


def _pets09(folder: Path, detections: Path) -> tuple[Path, Path, list[str]]:
    """PETS09-S2L1 second half: gt renumbered from 1 and the detections with it."""
    import pets09_pipeline as pp

    first, _, _ = pp.build_gt(folder / "gt")
    dets = folder / "dets"
    dets.mkdir()
    out = []
    for line in detections.read_text(encoding="utf-8").splitlines():
        head, sep, rest = line.partition(",")
        out.append(f"{int(head) - first + 1}{sep}{rest}" if head.isdigit() else line)
    (dets / f"{pp.SEQ}.txt").write_text("\n".join(out) + "\n", encoding="utf-8")
    return dets, folder / "gt", [pp.SEQ]


def _in_sequence(folder: Path, detections: Path, train: Path) -> tuple[Path, Path, list[str]]:
    """Second halves, each sequence's covariance model fitted on its *own* first half.

    The protocol of issue #29's held-out crowded sequence ("covariances fitted on its own
    first half"): in domain and in scene, the most favourable case for the covariance
    model, and the one where the calibrated presets lost there.
    """
    sources = find_sequences(detections, train)
    names = [s.name for s in sources]
    gt = folder / "gt_second_half"
    write_half_split_gt(train, gt, split="second_half", sequences=names)
    dets = cv.covariances_per_sequence(
        sources, folder / "dets", lambda s: cv.second_half_detections(s, folder),
        lambda s: collect_matches(s, split_frames(s.gt_dir, "first_half")))
    return dets, gt, names


def _datasets(args: argparse.Namespace) -> dict[str, tuple[Path, Path, list[str], float, str]]:
    """name -> (detections, gt, sequences, min box area, benchmark)."""
    c, data = args.cache, args.data
    if args.in_sequence:
        m17, m15 = data / "MOT17", data / "MOT15"
        return {
            "MOT17 half-val, in-sequence covariances": (*_cached(c, "mot17_inseq", lambda f: (
                _in_sequence(f, m17 / "detections" / "yolox_x_ablation", m17 / "train"))),
                100.0, "MOT17"),
            "MOT15 second halves, in-sequence covariances": (*_cached(c, "mot15_inseq", lambda f: (
                _in_sequence(f, m15 / "detections" / "sort_frcnn", m15 / "train"))),
                0.0, "MOT15"),
        }
    out = {
        "MOT17 half-val, LOO covariances": (*_cached(c, "mot17", lambda f: cv._mot17_data(data, f)),
                                            100.0, "MOT17"),
        "MOT15, MOT17 covariance model": (*_cached(c, "mot15", lambda f: cv._mot15_data(data, f)),
                                          0.0, "MOT15"),
        "MOT15, in-domain LOO model": (*_cached(c, "mot15in",
                                                lambda f: cv._mot15_indomain_data(data, f)),
                                       0.0, "MOT15"),
    }
    # Transfer without labels in the other direction (session 19; not checks of the issue):
    # a model fitted on MOT15's Faster R-CNN boxes carried to MOT17's YOLOX-X, whose boxes
    # are tighter (the model reads as ~10 times too cautious, the direction that costs the
    # covariance filter), and the MOT17 model on the pets09-person detector.
    out[TRANSFER_MOT17] = (*_cached(c, "mot17_mot15model", lambda f: _mot17_mot15_model(
        f, data)), 100.0, "MOT17")
    if args.pets09_detections is not None:
        out["PETS09-S2L1 second half"] = (
            *_cached(c, "pets09", lambda f: _pets09(f, args.pets09_detections)), 0.0, "MOT15")
        out[TRANSFER_PETS09] = (*_cached(c, "pets09_mot17model", lambda f: _pets09_mot17_model(
            f, data, args.pets09_detections)), 0.0, "MOT15")
    return out


#: The two transfer sets of session 19 (``protocol`` only; scored with the checks of the
#: MOT15 sets: HOTA and IDF1 not lower, MOTA at least baseline - 0.1).
TRANSFER_MOT17 = "Transfer: MOT17 half-val, MOT15 covariance model"
TRANSFER_PETS09 = "Transfer: PETS09-S2L1 second half, MOT17 covariance model"


def _mot17_mot15_model(folder: Path, data: Path) -> tuple[Path, Path, list[str]]:
    """MOT17 val halves (YOLOX-X) with the model fitted on all of MOT15 train."""
    model = cv.model_fitted_on(find_sequences(data / "MOT15" / "detections" / "sort_frcnn",
                                              data / "MOT15" / "train"), ("all",))
    m17 = data / "MOT17"
    sources = find_sequences(m17 / "detections" / "yolox_x_ablation", m17 / "train")
    names = [s.name for s in sources]
    gt = folder / "gt_val_half"
    write_half_split_gt(m17 / "train", gt, split="second_half", sequences=names)
    dets = folder / "dets"
    dets.mkdir()
    for s in sources:
        info = read_seqinfo(s.gt_dir / "seqinfo.ini")
        cv.apply_model(model, cv.second_half_detections(s, folder), dets / f"{s.name}.txt",
                       (float(info.im_width), float(info.im_height)), min_score=0.1)
    return dets, gt, names


def _pets09_mot17_model(folder: Path, data: Path, detections: Path
                        ) -> tuple[Path, Path, list[str]]:
    """PETS09-S2L1's second half (`pets09-person`) with the model fitted on all of MOT17
    (both halves, as the MOT15 transfer set) in place of the detector's own covariances."""
    import pets09_pipeline as pp

    model = cv.mot17_model(data)
    (folder / "own").mkdir()
    own, gt, names = _pets09(folder / "own", detections)
    dets = folder / "dets"
    dets.mkdir()
    info = read_seqinfo(gt / pp.SEQ / "seqinfo.ini")
    cv.apply_model(model, own / f"{pp.SEQ}.txt", dets / f"{pp.SEQ}.txt",
                   (float(info.im_width), float(info.im_height)), min_score=0.1)
    return dets, gt, names


def _configs(tr: str) -> list[tuple[str, Any]]:
    """(label, config) of one tracker's rows."""
    b = baseline(tr)  # type: ignore[call-overload]
    cal = uncertaintytrack(tr, variant="calibrated")  # type: ignore[call-overload]
    rows = [("baseline", b),
            ("NSA control", dataclasses.replace(b, uncertainty=UncertaintyConfig(
                measurement_noise="nsa"))),
            ("calibrated preset", cal)]
    for e in EXEMPT:
        unc = dataclasses.replace(cal.uncertainty, birth_occlusion_exempt=e)
        rows.append((f"calibrated + occlusion exempt {e}", dataclasses.replace(cal, uncertainty=unc)))
    if tr == "ocsort":  # the preset's parts apart (session 17): tentative births, and
        # occlusion.md's re-find by the grown covariance; its birth hold-back, not kept
        def part(label: str, **fields: Any) -> tuple[str, Any]:
            return label, dataclasses.replace(
                cal, uncertainty=dataclasses.replace(cal.uncertainty, **fields))

        rows += [part("calibrated without the re-find stage", refind_gate=None),
                 part("calibrated without tentative births", birth_persistence=None),
                 part("calibrated, the gate alone (before session 16)", birth_persistence=None,
                      refind_gate=None),
                 part("calibrated + birth hold-back", birth_suppression_gate=CHI2_4DOF_95)]
    if tr == "bytetrack":  # the preset's parts apart: its birth gate, its scale guard
        rows += [
            ("calibrated without the birth gate", dataclasses.replace(
                cal, uncertainty=dataclasses.replace(cal.uncertainty, birth_max_uncertainty=None))),
            ("calibrated, R as given (before session 19)", dataclasses.replace(
                cal, uncertainty=dataclasses.replace(cal.uncertainty, covariance_scale="fixed"))),
        ]
    return rows


# --- anatomy -------------------------------------------------------------------------


def _crowded_mot15(gt: Path, names: list[str], k: int = 3) -> list[str]:
    """The `k` MOT15 sequences with the most ground-truth people per frame (printed)."""
    from utrack_core.boxes import box_iou
    from utrack_core.io import read_mot_ground_truth

    stats = []
    for seq in names:
        frames = [a for _, a in read_mot_ground_truth(gt / seq / "gt" / "gt.txt")]
        per, over = [], []
        for a in frames:
            b = a.boxes[a.scores > 0]
            per.append(len(b))
            if len(b) > 1:
                iou = box_iou(b, b)
                np.fill_diagonal(iou, 0.0)
                over.append(float((iou.max(axis=1) > 0.3).mean()))
        stats.append((seq, float(np.mean(per)), float(np.mean(over)) if over else 0.0))
    stats.sort(key=lambda r: -r[1])
    print(table(["MOT15 sequence", "people / frame", "share overlapping (IoU > 0.3)"],
                [list(r) for r in stats]))
    return [r[0] for r in stats[:k]]


def _gate_anatomy(cfg: Any, dets: Path, gt: Path, seqs: list[str], bench: str,
                  min_area: float) -> Counter[tuple[str, str, str]]:
    """Held-back births of `cfg` counted by (fate, feature, bin) over `seqs`."""
    from utrack_core.trackers import _birth_gate

    counts: Counter[tuple[str, str, str]] = Counter()
    real_gate = _birth_gate.sure_births
    try:
        for seq in seqs:
            _GateSpy(cfg, gt / seq, bench, counts, real_gate).run(dets / f"{seq}.txt", min_area)
    finally:
        _birth_gate.sure_births = real_gate
    return counts


class _GateSpy:
    """Runs one sequence with the birth gate observed: each held-back detection is
    classified against the ground truth and the frame's output."""

    def __init__(self, cfg: Any, seq_dir: Path, bench: str,
                 counts: Counter[tuple[str, str, str]], gate: Any) -> None:
        from utrack_core.io import read_mot_ground_truth
        from utrack_core.io.runner import build_tracker

        info = read_seqinfo(seq_dir / "seqinfo.ini")
        self.size = (float(info.im_width), float(info.im_height))
        self.length = info.seq_length
        self.truth = dict(read_mot_ground_truth(seq_dir / "gt" / "gt.txt"))
        self.bench, self.counts, self.gate = bench, counts, gate
        self.frame, self.scores = 0, np.zeros(0)
        self.pending: list[Any] = []
        self.tracker = build_tracker(cfg)
        self.plain_update = self.tracker.update

    def sure_births(self, births: Any, ratio: Any, limit: float, exempt: Any, boxes: Any,
                    track_boxes: Any) -> Any:
        from utrack_core.boxes import _iou_parts
        from utrack_core.trackers._birth_gate import max_overlap_share

        sure = self.gate(births, ratio, limit, exempt, boxes, track_boxes)
        held = births[~sure]
        if len(held):
            own = max_overlap_share(boxes, held, np.zeros((0, 4)))
            inter, _, area, _ = _iou_parts(boxes[held], track_boxes, 0.0)
            trk = inter.max(axis=1, initial=0.0) / area
            self.pending.append(np.column_stack(
                [boxes[held], np.maximum(own, trk), own, trk, self.scores[held]]))
        return sure

    def update(self, d: Any, **kw: Any) -> Any:
        from utrack_core.boxes import box_iou

        self.frame += 1
        self.scores = d.scores
        out = self.plain_update(d, **kw)
        ann = self.truth.get(self.frame)
        if ann is not None:
            for rows in self.pending:
                _classify(rows, out, ann, self.bench, self.size, self.counts, box_iou)
        self.pending.clear()
        return out

    def run(self, det_file: Path, min_area: float) -> None:
        from utrack_core.io.runner import track_file
        from utrack_core.trackers import _birth_gate

        self.tracker.update = self.update  # type: ignore[method-assign,assignment]
        _birth_gate.sure_births = self.sure_births
        with tempfile.TemporaryDirectory() as tmp:
            track_file(self.tracker, det_file, Path(tmp) / "out.txt", first_frame=1,
                       last_frame=self.length, min_box_area=min_area)


def _bin(value: float, edges: tuple[float, ...]) -> str:
    lo = max((e for e in edges if e <= value), default=edges[0])
    hi = min((e for e in edges if e > value), default=None)
    return f"[{lo:g}, {hi:g})" if hi is not None else f">= {lo:g}"


def _classify(rows: Any, out: Any, ann: Any, bench: str, size: tuple[float, float],
              counts: Counter[tuple[str, str, str]], box_iou: Any) -> None:
    """Sort one frame's held-back detections (see the module notes) into `counts`."""
    ped = ann.scores > 0 if bench == "MOT15" else (ann.labels == 1) & (ann.scores > 0)
    g = ann.boxes[ped]
    W, H = size
    for r in rows:
        fate = "false"
        if len(g):
            iou = box_iou(r[None, :4], g)[0]
            j = int(iou.argmax())
            if iou[j] >= 0.5:
                covered = len(out) and box_iou(g[j : j + 1], out.boxes)[0].max() >= 0.5
                fate = "duplicate" if covered else "held back"
        m = 0.01
        trunc = r[0] <= m * W or r[1] <= m * H or r[2] >= (1 - m) * W or r[3] >= (1 - m) * H
        for feat, val in (("overlap share", _bin(r[4], (0.0, 0.1, 0.25, 0.5, 0.75))),
                          ("overlap with detections", _bin(r[5], (0.0, 0.25, 0.5))),
                          ("overlap with tracks", _bin(r[6], (0.0, 0.25, 0.5))),
                          ("at the border", "yes" if trunc else "no"),
                          ("score", _bin(r[7], (0.6, 0.7, 0.8, 0.9)))):
            counts[(fate, feat, val)] += 1


def _print_anatomy(title: str, counts: Counter[tuple[str, str, str]]) -> list[list[Any]]:
    fates = ("false", "duplicate", "held back")
    rows = []
    for feat in ("overlap share", "overlap with detections", "overlap with tracks",
                 "at the border", "score"):
        for val in sorted({v for (_, f, v) in counts if f == feat}):
            n = [counts[(fate, feat, val)] for fate in fates]
            tot = sum(n)
            rows.append([feat, val, *n, f"{100.0 * n[2] / tot:.0f} %" if tot else ""])
    print(f"\n{title}: held-back births")
    print(table(["feature", "bin", *fates, "held back %"], rows))
    return rows


def _anatomy(sets: dict[str, Any]) -> None:
    d17, g17, _, _, _ = sets["MOT17 half-val, LOO covariances"]
    d15, g15, n15, _, _ = sets["MOT15, in-domain LOO model"]
    print("\nMOT15 train, density of the ground truth")
    crowded = _crowded_mot15(g15, n15)
    print(f"crowded MOT15 sequences: {', '.join(crowded)}")
    for tr in ("bytetrack", "ocsort"):
        cal = uncertaintytrack(tr, variant="calibrated")
        _print_anatomy(f"{tr} calibrated, MOT17-04 val half (LOO covariances)",
                       _gate_anatomy(cal, d17, g17, ["MOT17-04-FRCNN"], "MOT17", 100.0))
        _print_anatomy(f"{tr} calibrated, MOT15 {'/'.join(crowded)} (in-domain covariances)",
                       _gate_anatomy(cal, d15, g15, crowded, "MOT15", 0.0))
    print("\nIdentity switches by kind, MOT17-04 val half (calibrated_variant's CLEAR sorting)")
    for tr in ("bytetrack", "ocsort"):
        for lab, cfg in _configs(tr):
            if lab not in ("baseline", "calibrated preset",
                           f"calibrated + occlusion exempt {CANDIDATE}"):
                continue
            kinds = cv._switch_anatomy(cfg, d17, g17, ["MOT17-04-FRCNN"])
            print(f"  {tr} {lab}: {sum(kinds.values())} switches")
            for kind, count in sorted(kinds.items(), key=lambda kv: -kv[1]):
                print(f"    {count:4d}  {kind}")


# --- protocol ------------------------------------------------------------------------


def _checks(name: str, recs: list[dict[str, Any]]) -> list[list[Any]]:
    """Issue #29's checks of each calibrated row against its baseline and NSA control."""
    mot17 = name.startswith("MOT17")
    out = []
    for tr in ("bytetrack", "ocsort"):
        by = {r["label"]: r for r in recs if r["group"] == tr}
        b, nsa = by["baseline"], by["NSA control"]
        for lab, r in by.items():
            if not lab.startswith("calibrated"):
                continue
            d = {k: r[k] - b[k] for k in ("HOTA", "IDF1", "MOTA")}
            ids = 100.0 * (r["IDs"] - b["IDs"]) / b["IDs"] if b["IDs"] else 0.0
            ok = [d["HOTA"] >= 0, d["IDF1"] >= 0, d["MOTA"] >= -0.1]
            if mot17:
                ok += [ids <= -15.0, r["HOTA"] > nsa["HOTA"] or r["IDF1"] > nsa["IDF1"]]
            out.append([name, tr, lab, d["HOTA"], d["IDF1"], d["MOTA"], f"{ids:+.1f} %",
                        "pass" if all(ok) else "fail"])
    return out


def _protocol(sets: dict[str, Any], workers: int) -> None:
    checks = []
    for name, (dets, gt, names, area, bench) in sets.items():
        print(f"\n{name} ({len(names)} sequences)")
        jobs = [(tr, lab, cfg, dets, gt, names, area, bench)
                for tr in ("bytetrack", "ocsort") for lab, cfg in _configs(tr)]
        recs = cv._run(jobs, workers)
        print(table(["tracker", "row", *COLUMNS],
                    [[r["group"], r["label"], *[r[k] for k in COLUMNS]] for r in recs]))
        checks += _checks(name, recs)
    print("\nChecks of issue #29 (row minus its own baseline; MOT17 also IDs <= -15 % and "
          "HOTA or IDF1 above the NSA control)")
    print(table(["data", "tracker", "row", "dHOTA", "dIDF1", "dMOTA", "dIDs", "check"], checks))


#: ``birth_max_uncertainty`` values of the ``gates`` part: the calibrated variant's grid
#: (benchmarks/calibrated_variant.py), and 3.0, where the gate hardly fires.
GATES = (1.25, 1.5, 1.75, 2.0, 2.5, 3.0)


def _gates(sets: dict[str, Any], workers: int) -> None:
    """The calibrated OC-SORT's birth gate at each of GATES, held back while uncertain or
    started as a tentative track (``birth_persistence``, ``min_hits``), on every set; the
    baseline for reference."""
    cal = uncertaintytrack("ocsort", variant="calibrated")
    for name, (dets, gt, names, area, bench) in sets.items():
        print(f"\n{name} ({len(names)} sequences)")
        jobs = [("ocsort", "baseline", baseline("ocsort"), dets, gt, names, area, bench)]
        for gate in GATES:
            for pers in (None, cal.min_hits):
                unc = dataclasses.replace(cal.uncertainty, birth_max_uncertainty=gate,
                                          birth_persistence=pers)
                jobs.append(("ocsort", f"gate {gate}, persistence {pers}",
                             dataclasses.replace(cal, uncertainty=unc), dets, gt, names, area,
                             bench))
        recs = cv._run(jobs, workers)
        print(table(["row", *COLUMNS], [[r["label"], *[r[k] for k in COLUMNS]] for r in recs]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--cache", type=Path, default=None,
                   help="folder for the detection sets (default: temporary)")
    p.add_argument("--pets09-detections", type=Path, default=None)
    p.add_argument("--part", choices=["all", "anatomy", "protocol", "gates"], default="all")
    p.add_argument("--workers", type=int, default=2, help="rows scored in parallel")
    p.add_argument("--in-sequence", action="store_true",
                   help="instead of the other sets: MOT17 and MOT15 second halves, each "
                        "sequence's covariances fitted on its own first half")
    args = p.parse_args(argv)
    for need in (args.data / "MOT17" / "train", args.data / "MOT15" / "train"):
        if not need.is_dir():
            print(f"needs {need} (the team's shared data)", file=sys.stderr)
            return 1
    start = time.perf_counter()
    print_environment(environment())
    with tempfile.TemporaryDirectory() as tmp:
        if args.cache is None:
            args.cache = Path(tmp)
        sets = _datasets(args)
        if args.part in ("all", "anatomy"):
            _anatomy(sets)
        if args.part in ("all", "protocol"):
            _protocol(sets, args.workers)
        if args.part in ("all", "gates"):
            _gates(sets, args.workers)
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""ByteTrack and OC-SORT on MOT17 half-val next to the official implementations' scores.

Runs our trackers (official settings, the `plain` variants of ../shared/reference) on the
YOLOX-X ablation detections of the 7 val halves, scores them with TrackEval against
`reference/gt_val_half/` and prints HOTA, DetA, AssA, MOTA, IDF1, FP, FN, IDs next to the
reference rows of `reference/trackeval_summary.json`, per sequence and combined.

  python benchmarks/mot17_parity.py [--shared ../shared] [--output DIR]

Target: every sequence within 0.05 HOTA and the same IDs count.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table

from utrack_core.eval import evaluate_mot_challenge, half_split_range
from utrack_core.io import read_seqinfo
from utrack_core.io.runner import build_tracker, track_file, tracker_config

METRICS = ["HOTA", "DetA", "AssA", "MOTA", "IDF1", "FP", "FN", "IDs"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shared", type=Path, default=SHARED)
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/mot17_parity.json"))
    args = p.parse_args(argv)
    env = environment()
    print_environment(env)
    ref_dir = args.shared / "reference"
    dets = args.shared / "data" / "MOT17" / "detections" / "yolox_x_ablation"
    train = args.shared / "data" / "MOT17" / "train"
    gt = ref_dir / "gt_val_half"
    reference = json.loads((ref_dir / "trackeval_summary.json").read_text())
    seqs = [line.strip() for line in (gt / "seqmap.txt").read_text().splitlines()[1:] if line.strip()]
    print(f"# data: {dets}; gt {gt}; sequences {seqs}")
    out: dict = {"environment": env, "trackers": {}}
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for name, ref_key in (("bytetrack", "bytetrack_plain"), ("ocsort", "ocsort_plain")):
            res = Path(tmp) / name
            res.mkdir()
            for seq in seqs:
                n = read_seqinfo(train / seq / "seqinfo.ini").seq_length
                first, last = half_split_range(n, "second_half")
                track_file(build_tracker(tracker_config(name)), dets / (seq.replace("FRCNN", "SDP") + ".txt"),
                           res / f"{seq}.txt", first_frame=first, last_frame=last, renumber=True)
            ev = evaluate_mot_challenge(gt, res, sequences=seqs)
            rows = []
            recs = {}
            for seq in [*seqs, "COMBINED"]:
                ours = ev.combined if seq == "COMBINED" else ev.sequences[seq]
                ref = reference[ref_key]["COMBINED_SEQ" if seq == "COMBINED" else seq]
                mine = {k: getattr(ours, k) for k in METRICS}
                theirs = {k: ref["IDSW" if k == "IDs" else k] for k in METRICS}
                dh = mine["HOTA"] - theirs["HOTA"]
                same = abs(dh) <= 0.05 and mine["IDs"] == theirs["IDs"]
                ok &= same
                recs[seq] = {"ours": mine, "reference": theirs, "within_target": same}
                rows.append([seq, *[mine[k] for k in METRICS], f"{dh:+.4f}", theirs["IDs"], "yes" if same else "NO"])
            print(f"\n{name} vs {ref_key}")
            print(table(["sequence", *METRICS, "dHOTA", "ref IDs", "target"], rows))
            out["trackers"][name] = recs
    out["all_within_target"] = ok
    save_json(args.output, out)
    print(f"\nall sequences within 0.05 HOTA with the same IDs: {ok}  (saved {args.output})")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

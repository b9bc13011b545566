"""How much of the gap to BoT-SORT is its thresholds? (issue #27)

  python benchmarks/botsort_thresholds.py [--data ../shared/data] [--cache DIR] [--sets mot17,mot15]

BoT-SORT's published MOT17 tracking arguments (NirAharon/BoT-SORT, ``tools/track.py``
``make_parser`` and ``tracker/bot_sort.py``, commit f385c66) mapped onto ``ByteTrackConfig``:

=======================  ============================  ======================  ==========
BoT-SORT                 value                         ``ByteTrackConfig``     ours
=======================  ============================  ======================  ==========
track_high_thresh        0.6                           high_score_threshold    0.6
track_low_thresh         0.1                           low_score_threshold     0.1
new_track_thresh         0.7                           high + new_track_score  0.6 + 0.1
                                                       _margin
match_thresh             0.8 (on ``1 - IoU * score``)  first_round_max_cost    **0.9**
second round (literal)   0.5 (on ``1 - IoU``)          second_round_max_cost   0.5
unconfirmed (literal)    0.7 (score-fused)             unconfirmed_max_cost    0.7
duplicates (literal)     0.15                          duplicate_max_cost      0.15
track_buffer, fps        30, 30                        track_buffer,           30, 30
                                                       frame_rate
fuse_score               ``not mot20``: on             fuse_score              on
=======================  ============================  ======================  ==========

So the published defaults differ from ours in ``match_thresh`` only: setting
``botsort`` is ``first_round_max_cost=0.8``. ``--default-parameters`` (the paper's runs)
also sets ``track_buffer`` per sequence *name*: 14 for MOT17-05 (and -06), 25 for MOT17-13
(and -14), 30 elsewhere (and per-name ``track_high_thresh`` on test sequences only):
setting ``botsort-per-sequence``, reported as BoT-SORT's own numbers are made, never a
candidate for a preset (it is tuning by sequence name). It has no MOT15 setting, so MOT15
gets ``ours`` and ``botsort`` only.

Sets (built and cached by benchmarks/occlusion.py's helpers, ``--cache``):

``mot17``  MOT17 half-val, YOLOX-X ablation detections, BoT-SORT's GMC files sliced to the
           val halves with the command line's 1 px dead-band (docs/camera_motion.md),
           minimum box area 100; the calibrated rows use leave-one-sequence-out
           covariances (benchmarks/calibrated_variant.py).
``mot15``  MOT15 train, SORT's Faster R-CNN detections, covariance model fitted on all of
           MOT17; no camera motion.

Trackers: ByteTrack and UT-ByteTrack (calibrated). Nothing is random or tuned: the values
are BoT-SORT's published ones.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table
from occlusion import _mot15, _mot17

from utrack_core.camera_motion import MIN_WARP_SHIFT_PX
from utrack_core.eval import evaluate_mot_challenge
from utrack_core.io import read_seqinfo
from utrack_core.io.runner import build_tracker, track_file
from utrack_core.presets import baseline, uncertaintytrack

COLUMNS = ["HOTA", "AssA", "DetA", "IDF1", "MOTA", "IDs"]
#: BoT-SORT's ``--default-parameters`` track_buffer of the MOT17 val sequences it names.
BOTSORT_BUFFER = {"MOT17-05-FRCNN": 14, "MOT17-13-FRCNN": 25}
Setting = Callable[[Any, str], Any]  # (config, sequence) -> config
SETTINGS: dict[str, Setting] = {
    "ours": lambda cfg, seq: cfg,
    "botsort": lambda cfg, seq: dataclasses.replace(cfg, first_round_max_cost=0.8),
    "botsort-per-sequence": lambda cfg, seq: dataclasses.replace(
        cfg, first_round_max_cost=0.8, track_buffer=BOTSORT_BUFFER.get(seq, 30)),
}
SET_SETTINGS = {"mot17": list(SETTINGS), "mot15": ["ours", "botsort"]}


def _run_row(cfg: Any, setting: Setting, dets: Path, ds: dict[str, Any]) -> dict[str, Any]:
    """Track every sequence of `ds` with ``setting(cfg, sequence)`` and score it."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for seq in ds["names"]:
            info = read_seqinfo(ds["info"] / seq / "seqinfo.ini")
            n = read_seqinfo(ds["gt"] / seq / "seqinfo.ini").seq_length
            cam = None if ds["gmc"] is None else ds["gmc"] / f"GMC-{seq}.txt"
            track_file(build_tracker(setting(cfg, seq)), dets / f"{seq}.txt", out / f"{seq}.txt",
                       first_frame=1, last_frame=n, min_box_area=ds["min_area"],
                       camera_motion=cam, camera_motion_min_shift=MIN_WARP_SHIFT_PX,
                       image_size=(float(info.im_width), float(info.im_height)))
        ev = evaluate_mot_challenge(ds["gt"], out, sequences=ds["names"], benchmark=ds["bench"])
    return {**{k: getattr(ev.combined, k) for k in COLUMNS},
            "sequences": {n: {k: getattr(s, k) for k in COLUMNS}
                          for n, s in ev.sequences.items()}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/botsort_thresholds"))
    p.add_argument("--cache", type=Path, default=None, help="keep the built data sets here")
    p.add_argument("--sets", default="mot17,mot15")
    args = p.parse_args(argv)
    env = environment()
    print_environment(env)
    print("# command: python benchmarks/botsort_thresholds.py " + " ".join(argv or sys.argv[1:])
          + f"; no randomness; data {args.data}; BoT-SORT per-sequence buffers {BOTSORT_BUFFER}")
    trackers = [("ByteTrack", baseline("bytetrack"), "plain"),
                ("UT-ByteTrack (calibrated)", uncertaintytrack("bytetrack", variant="calibrated"),
                 "cov")]
    start = time.perf_counter()
    records = []
    with tempfile.TemporaryDirectory() as tmp_s:
        cache = args.cache or Path(tmp_s)
        makers = {"mot17": lambda: _mot17(args.data, cache), "mot15": lambda: _mot15(args.data, cache)}
        for name in args.sets.split(","):
            ds = makers[name]()
            for label, cfg, dets in trackers:
                for setting in SET_SETTINGS[name]:
                    rec = {"set": name, "tracker": label, "setting": setting,
                           **_run_row(cfg, SETTINGS[setting], ds[dets], ds)}
                    records.append(rec)
                    print(f"  {name:6s} {label:26s} {setting:21s} " + " ".join(
                        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                        for k in COLUMNS), flush=True)
    header = ["set", "tracker", "setting", *COLUMNS]
    print(table(header, [[r["set"], r["tracker"], r["setting"], *[r[k] for k in COLUMNS]]
                         for r in records]))
    args.output.mkdir(parents=True, exist_ok=True)
    save_json(args.output / "botsort_thresholds.json",
              {"environment": env, "seconds": time.perf_counter() - start,
               "per_sequence_buffer": BOTSORT_BUFFER, "rows": records})
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

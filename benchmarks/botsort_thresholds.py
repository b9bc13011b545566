"""How much of the gap to BoT-SORT is its thresholds? (issue #27)

  python benchmarks/botsort_thresholds.py [--data ../shared/data] [--cache DIR] [--sets mot17,mot15]
                                          [--part thresholds|outputs]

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

``--part outputs`` measures BoT-SORT's *output conventions* instead (evaluation protocol,
not tracking: the tracks themselves are the same, only what is written differs):

``unconfirmed``  BoT-SORT returns ``output_stracks = [t for t in self.tracked_stracks]``
                 (its ``if track.is_activated`` filter commented out): tracks born this
                 frame are written in their first frame, before a second match confirms
                 them. ByteTrack (and ours) writes activated ones only. Emulated without
                 touching the tracker: after each ``update`` the tracker's tracked list
                 (store rows ``[0, _n_tracked)``) is read and its rows with ``activated``
                 false are written too, with their Kalman box (the detection) and score.
``writer``       BoT-SORT's ``tools/track.py`` keeps a box when ``w * h > 10`` and not
                 ``w / h > 1.6`` (``--min_box_area`` 10, ``--aspect_ratio_thresh`` 1.6),
                 written with 2 decimals. ByteTrack's evaluator (``mot_evaluator.py``)
                 keeps ``w * h > 100`` and not ``w / h > 1.6``: row ``aspect``. Our
                 protocol keeps ``w * h > 100`` (MOT17; MOT15: every box), no aspect filter.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_run, table
from occlusion import _mot15, _mot17

from utrack_core.camera_motion import MIN_WARP_SHIFT_PX
from utrack_core.eval import evaluate_mot_challenge
from utrack_core.io import read_seqinfo
from utrack_core.io.runner import build_tracker, track_file
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.trackers._np_track import mean_to_xyxy
from utrack_core.tracks import Tracks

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


class Output(NamedTuple):
    """What is written of the tracker's output (``--part outputs``)."""

    unconfirmed: bool = False  # also the tracked list's unconfirmed tracks (BoT-SORT)
    min_area: float | None = None  # keep w * h > min_area; None: the set's protocol
    max_aspect: float | None = None  # drop w / h > max_aspect (both official writers)
    decimals: int | None = None  # rounding of boxes and scores; None: exact


OURS = Output()
BOTSORT_WRITER = Output(min_area=10.0, max_aspect=1.6, decimals=2)
OUTPUTS: dict[str, Output] = {
    "ours": OURS,
    "aspect": Output(max_aspect=1.6),  # ByteTrack's evaluator on MOT17: area > 100 too
    "writer": BOTSORT_WRITER,
    "unconfirmed": Output(unconfirmed=True),
    "unconfirmed+writer": BOTSORT_WRITER._replace(unconfirmed=True),
}
#: (threshold setting, output) rows of ``--part outputs``; the last row is BoT-SORT's
#: thresholds (per-name buffers included) and outputs together, on MOT17 only.
OUTPUT_ROWS = {"mot17": [("ours", o) for o in OUTPUTS] + [("botsort-per-sequence",
                                                            "unconfirmed+writer")],
               "mot15": [("ours", o) for o in OUTPUTS]}


class _Written:
    """A ByteTrack whose ``update`` returns what `output` writes (plus counts of the rows).

    Reads the tracker's private store (``_store``, ``_n_tracked``): a measurement only,
    the tracking is unchanged (the filters act on the returned rows, never on the state).
    """

    def __init__(self, tracker: Any, output: Output) -> None:
        self.tracker, self.output = tracker, output
        self.added = self.dropped = 0

    def reset(self) -> None:
        self.tracker.reset()

    def update(self, detections: Any, **kwargs: Any) -> Tracks:
        out: Tracks = self.tracker.update(detections, **kwargs)
        if self.output.unconfirmed:
            out = self._with_unconfirmed(out)
        if self.output.max_aspect is not None and len(out):
            wh = out.boxes[:, 2:] - out.boxes[:, :2]
            keep = ~(wh[:, 0] / wh[:, 1] > self.output.max_aspect)
            self.dropped += int((~keep).sum())
            out = out[keep]
        return out

    def _with_unconfirmed(self, out: Tracks) -> Tracks:
        """`out` and the tracked list's unconfirmed rows (born this frame: their box is the
        detection's, as BoT-SORT's ``tlwh`` of a fresh ``STrack``)."""
        s = self.tracker._store
        rows = np.flatnonzero(~s.activated[: self.tracker._n_tracked])
        if len(rows) == 0:
            return out
        if (s.start_frame[rows] != self.tracker.frame_id).any():  # (tentative births)
            raise RuntimeError("an unconfirmed track older than this frame: not BoT-SORT's")
        self.added += len(rows)
        k = len(rows)
        return Tracks(ids=np.concatenate([out.ids, s.id[rows]]),
                      boxes=np.concatenate([out.boxes, mean_to_xyxy(s.mean[rows])]),
                      covariances=np.concatenate([out.covariances, np.zeros((k, 4, 4))]),
                      scores=np.concatenate([out.scores, s.score[rows]]),
                      labels=np.concatenate([out.labels, s.label[rows]]),
                      detection_index=np.concatenate([out.detection_index, s.det_index[rows]]))


def _run_row(cfg: Any, setting: Setting, dets: Path, ds: dict[str, Any],
             output: Output = OURS) -> dict[str, Any]:
    """Track every sequence of `ds` with ``setting(cfg, sequence)``, write `output`, score."""
    counts = {"unconfirmed rows": 0, "aspect-dropped rows": 0, "written rows": 0}
    area = ds["min_area"] if output.min_area is None else output.min_area
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for seq in ds["names"]:
            info = read_seqinfo(ds["info"] / seq / "seqinfo.ini")
            n = read_seqinfo(ds["gt"] / seq / "seqinfo.ini").seq_length
            cam = None if ds["gmc"] is None else ds["gmc"] / f"GMC-{seq}.txt"
            tracker = build_tracker(setting(cfg, seq))
            written = tracker if output == OURS else _Written(tracker, output)
            res = track_file(written, dets / f"{seq}.txt", out / f"{seq}.txt",
                             first_frame=1, last_frame=n, min_box_area=area,
                             decimals=output.decimals, camera_motion=cam,
                             camera_motion_min_shift=MIN_WARP_SHIFT_PX,
                             image_size=(float(info.im_width), float(info.im_height)))
            counts["written rows"] += res.rows
            if isinstance(written, _Written):
                counts["unconfirmed rows"] += written.added
                counts["aspect-dropped rows"] += written.dropped
        ev = evaluate_mot_challenge(ds["gt"], out, sequences=ds["names"], benchmark=ds["bench"])
    return {**{k: getattr(ev.combined, k) for k in COLUMNS}, **counts,
            "sequences": {n: {k: getattr(s, k) for k in COLUMNS}
                          for n, s in ev.sequences.items()}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/botsort_thresholds"))
    p.add_argument("--cache", type=Path, default=None, help="keep the built data sets here")
    p.add_argument("--sets", default="mot17,mot15")
    p.add_argument("--part", choices=["thresholds", "outputs"], default="thresholds",
                   help="BoT-SORT's thresholds (default) or its output conventions")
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
            rows = (OUTPUT_ROWS[name] if args.part == "outputs"
                    else [(st, "ours") for st in SET_SETTINGS[name]])
            for label, cfg, dets in trackers:
                for setting, output in rows:
                    rec = {"set": name, "tracker": label, "setting": setting, "output": output,
                           **_run_row(cfg, SETTINGS[setting], ds[dets], ds, OUTPUTS[output])}
                    records.append(rec)
                    print(f"  {name:6s} {label:26s} {setting:21s} {output:19s} " + " ".join(
                        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                        for k in [*COLUMNS, "unconfirmed rows", "aspect-dropped rows"]),
                        flush=True)
    header = ["set", "tracker", "setting", "output", *COLUMNS, "+unconf", "-aspect"]
    print(table(header, [[r["set"], r["tracker"], r["setting"], r["output"],
                          *[r[k] for k in COLUMNS], r["unconfirmed rows"],
                          r["aspect-dropped rows"]] for r in records]))
    name = "botsort_thresholds" if args.part == "thresholds" else "botsort_outputs"
    save_run(args.output / f"{name}.json", env, start, per_sequence_buffer=BOTSORT_BUFFER,
             rows=records)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

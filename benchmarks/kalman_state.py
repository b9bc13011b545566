"""Does BoT-SORT's ``[cx, cy, w, h]`` Kalman state close the gap to BoT-SORT? (issue #27)

  python benchmarks/kalman_state.py [--data ../shared/data] [--cache DIR]
                                    [--sets mot17,mot15,pets09] [--pets-detections FILE]

ByteTrack's filter state is ``[cx, cy, a, h]`` with every noise term proportional to the
height and the aspect ratio's constant (``ByteTrackConfig.kalman_state="xyah"``, the
default). BoT-SORT's (NirAharon/BoT-SORT ``tracker/kalman_filter.py``; Ultralytics
``KalmanFilterXYWH``) is ``[cx, cy, w, h]``: the noise of ``cx``, ``w`` proportional to
the width, of ``cy``, ``h`` to the height, weights 1/20 and 1/160 in ``Q``, ``R`` and the
initial covariance, lost tracks with zero width and height velocity, and its camera warp
``kron(I_4, M)`` (``STrack.multi_gmc``): ``kalman_state="xywh"``. With detector
covariances (the calibrated rows) ``R`` is the detector's, mapped to ``[cx, cy, w, h]`` by
the linear Jacobian.

Sets (benchmarks/occlusion.py's helpers, cached under ``--cache``; the same as
benchmarks/botsort_thresholds.py):

``mot17``   MOT17 half-val, YOLOX-X ablation detections, BoT-SORT's GMC files (1 px
            dead-band), minimum box area 100; calibrated rows with leave-one-sequence-out
            covariances.
``mot15``   MOT15 train, SORT's Faster R-CNN, covariance model fitted on MOT17; no CMC.
``pets09``  PETS09-S2L1 second half, the ``pets09-person`` detector's own covariances
            (``--pets-detections``, the file benchmarks/pets09_pipeline.py writes; not
            needed once the cache holds the set); static camera, no CMC.

Trackers: ByteTrack and UT-ByteTrack (calibrated), each with ``xyah`` (the ``ours`` rows of
docs/camera_motion.md) and ``xywh``. Nothing is random or tuned: the values are BoT-SORT's
published ones.

The option did not meet the issue's rule (a gain on MOT17 + CMC in HOTA and IDF1, no loss
on MOT15) and was removed from the tracker again (docs/camera_motion.md, "BoT-SORT's Kalman state"): run this script
at commit 830202f (``git checkout 830202f -- src``), where ``kalman_state`` exists.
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

from _bench import SHARED, environment, print_environment, save_json, table
from botsort_thresholds import COLUMNS, _run_row
from occlusion import _mot15, _mot17, _pets09

from utrack_core.config import ByteTrackConfig
from utrack_core.presets import baseline, uncertaintytrack

STATES = ("xyah", "xywh")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/kalman_state"))
    p.add_argument("--cache", type=Path, default=None, help="keep the built data sets here")
    p.add_argument("--sets", default="mot17,mot15,pets09")
    p.add_argument("--pets-detections", type=Path, default=None,
                   help="the pets09-person detection file of frames 399-795 (set pets09)")
    args = p.parse_args(argv)
    if "kalman_state" not in {f.name for f in dataclasses.fields(ByteTrackConfig)}:
        print("ByteTrackConfig has no kalman_state here (removed after it was measured): "
              "run this script at commit 830202f (git checkout 830202f -- src)", file=sys.stderr)
        return 2
    env = environment()
    print_environment(env)
    rev = env.get("git", "unknown")
    print("# command: python benchmarks/kalman_state.py " + " ".join(argv or sys.argv[1:])
          + f"; git {rev}; no randomness; data {args.data}")
    trackers = [("ByteTrack", baseline("bytetrack"), "plain"),
                ("UT-ByteTrack (calibrated)", uncertaintytrack("bytetrack", variant="calibrated"),
                 "cov")]
    start = time.perf_counter()
    records = []
    with tempfile.TemporaryDirectory() as tmp_s:
        cache = args.cache or Path(tmp_s)
        makers = {"mot17": lambda: _mot17(args.data, cache),
                  "mot15": lambda: _mot15(args.data, cache),
                  "pets09": lambda: _pets09(args.pets_detections, cache)}
        for name in args.sets.split(","):
            if name == "pets09" and args.pets_detections is None and not (
                    cache / "pets09" / "done").is_file():
                print("  pets09 skipped: needs --pets-detections FILE or a cache that holds it")
                continue
            ds = makers[name]()
            for label, cfg, dets in trackers:
                for state in STATES:
                    def setting(c: Any, seq: str, state: str = state) -> Any:
                        return dataclasses.replace(c, kalman_state=state, backend="numpy")

                    rec = {"set": name, "tracker": label, "state": state,
                           **_run_row(cfg, setting, ds[dets], ds)}
                    records.append(rec)
                    print(f"  {name:6s} {label:26s} {state} " + " ".join(
                        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                        for k in COLUMNS), flush=True)
    print(table(["set", "tracker", "state", *COLUMNS],
                [[r["set"], r["tracker"], r["state"], *[r[k] for k in COLUMNS]]
                 for r in records]))
    args.output.mkdir(parents=True, exist_ok=True)
    save_json(args.output / "kalman_state.json",
              {"environment": env, "git": rev, "seconds": time.perf_counter() - start,
               "rows": records})
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Speed-up of ``utrack track --workers N`` (and ``--ray local``) over the serial run.

Builds a folder of MOT17 detection files (the 7 YOLOX-X ablation sequences, ``--copies``
copies each: 28 files by default), then runs ``utrack track --tracker ut-bytetrack`` over
it as a user would (a subprocess per run, start-up included): serially, with
``--workers N`` and, when Ray is installed, with ``--ray local``. Runs alternate
(serial, workers, ray, serial, ...) ``--repeats`` times so that load from other processes
hits every mode alike; the speed-up is the ratio of the medians, measured in this run.
Every output folder must be byte-identical to the serial one, or the script fails.

  python benchmarks/parallel_speed.py [--data ../shared/data/MOT17] [--workers 2]
      [--copies 4] [--repeats 2] [--output benchmarks/results/parallel_speed.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table


def _run(dets: Path, out: Path, extra: list[str]) -> float:
    if out.exists():
        shutil.rmtree(out)
    cmd = [sys.executable, "-m", "utrack_core.cli", "track", "--tracker", "ut-bytetrack",
           "--detections", str(dets), "--output", str(out), "--quiet", *extra]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - start


def _same(a: Path, b: Path) -> bool:
    names = sorted(p.name for p in a.glob("*.txt"))
    if names != sorted(p.name for p in b.glob("*.txt")):
        return False
    return all((a / n).read_bytes() == (b / n).read_bytes() for n in names)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--data", type=Path, default=SHARED / "data" / "MOT17")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--copies", type=int, default=4)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--no-ray", action="store_true", help="skip the --ray local runs")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/parallel_speed.json"))
    args = p.parse_args(argv)
    env = environment()
    print_environment(env)
    src = args.data / "detections" / "yolox_x_ablation"
    files = sorted(src.glob("*.txt"))
    if not files:
        print(f"needs the MOT17 detection files in {src}", file=sys.stderr)
        return 1
    modes = {"serial": [], f"--workers {args.workers}": ["--workers", str(args.workers)]}
    if not args.no_ray and importlib.util.find_spec("ray") is not None:
        modes["--ray local"] = ["--ray", "local"]
    times: dict[str, list[float]] = {m: [] for m in modes}
    identical: dict[str, bool] = {}
    loads: list[float] = []  # other processes compete for the cores: reported, not hidden
    with tempfile.TemporaryDirectory() as tmp:
        dets = Path(tmp) / "dets"
        dets.mkdir()
        for f in files:
            for c in range(args.copies):
                shutil.copyfile(f, dets / f"{f.stem}-copy{c + 1}.txt")
        n = len(list(dets.glob("*.txt")))
        print(f"# {n} detection files ({len(files)} sequences x {args.copies} copies) from {src}")
        for r in range(args.repeats):
            for mode, extra in modes.items():
                out = Path(tmp) / mode.replace(" ", "_").strip("-")
                times[mode].append(_run(dets, out, extra))
                loads.append(os.getloadavg()[0])
                print(f"  repeat {r + 1} {mode:14s} {times[mode][-1]:7.2f} s"
                      f"  (1-min load average after it: {loads[-1]:.1f})", flush=True)
                if mode != "serial":
                    identical[mode] = _same(Path(tmp) / "serial", out) and identical.get(mode, True)
    base = statistics.median(times["serial"])
    rows = []
    for mode, ts in times.items():
        med = statistics.median(ts)
        rows.append([mode, med, base / med, identical.get(mode, True)])
    print("\n" + table(["mode", "median s", "speed-up", "bytes = serial"], rows))
    save_json(
        args.output,
        {
            "environment": env,
            "files": n,
            "sequences": [f.stem for f in files],
            "copies": args.copies,
            "times_s": times,
            "speedup_vs_serial": {m: base / statistics.median(t) for m, t in times.items()},
            "identical_to_serial": identical,
            "load_average_after_each_run": loads,
        },
    )
    print(f"saved {args.output}")
    return 0 if all(identical.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())

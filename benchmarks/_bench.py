"""Shared helpers of the benchmark scripts (environment report, tables). Not library code."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: The team's shared data folder (data/, models/, reference/): $UTRACK_SHARED_DIR, else
#: ../shared beside the repository (docs/index.md, "Data").
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", REPO.parent / "shared"))


def missing_shared(*paths: Path) -> str | None:
    """One line naming the first of `paths` that does not exist and how to point at it."""
    for path in paths:
        if not path.exists():
            return (
                f"{path} does not exist: this benchmark reads the team's shared data folder "
                f"{SHARED} (default ../shared beside the repository); set UTRACK_SHARED_DIR to "
                "the folder that holds data/ and models/"
            )
    return None


def environment() -> dict[str, Any]:
    """Versions, machine and git revision, for reproducibility."""
    import numpy as np

    import utrack_core

    env: dict[str, Any] = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "utrack_core": utrack_core.__version__,
        "machine": platform.machine(),
        "processor": platform.processor() or "unknown",
        "cpus": os.cpu_count(),
    }
    for name in ("scipy", "lap", "trackeval", "torch"):
        try:
            env[name] = __import__(name).__version__
        except Exception:
            env[name] = None
    try:
        env["git"] = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(REPO), "status", "--porcelain"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        env["git_dirty"] = bool(dirty)
    except (OSError, subprocess.CalledProcessError):
        env["git"] = None
    return env


def print_environment(env: dict[str, Any]) -> None:
    print("# command: " + env["command"])
    print("# " + ", ".join(f"{k} {v}" for k, v in env.items() if k != "command"))


def save_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n")
    os.replace(tmp, path)


def save_run(path: Path, env: dict[str, Any], start: float, **fields: Any) -> None:
    """Write a run's JSON (environment, seconds since `start`, `fields`) and print its total."""
    seconds = time.perf_counter() - start
    save_json(path, {"environment": env, "seconds": seconds, **fields})
    print(f"total {seconds:.0f} s")


def save_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    os.replace(tmp, path)


def table(header: list[str], rows: list[list[Any]]) -> str:
    cells = [[str(c) for c in header]] + [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    out = []
    for k, r in enumerate(cells):
        out.append(
            "  ".join(
                c.rjust(w) if j else c.ljust(w)
                for j, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
        if k == 0:
            out.append("  ".join("-" * w for w in widths))
    return "\n".join(out)


def _fmt(c: Any) -> str:
    if isinstance(c, float):
        return f"{c:.2f}"
    return str(c)

"""The tracker code's line budget (issue #28): what a maintainer must read to change a tracker.

Counted as ``wc -l`` counts: ``trackers/`` (with the numba kernels), ``kalman.py``,
``matching.py`` and ``costs.py``. A change that needs more lines must take them from
somewhere else (or the budget must be renegotiated in an issue), not grow past it silently.
"""

from __future__ import annotations

from pathlib import Path

import utrack_core

BUDGET = 6000


def _tracker_code() -> list[Path]:
    root = Path(utrack_core.__file__).resolve().parent
    files = sorted((root / "trackers").rglob("*.py"))
    return files + [root / name for name in ("kalman.py", "matching.py", "costs.py")]


def test_tracker_code_is_within_its_line_budget() -> None:
    files = _tracker_code()
    assert any(p.parent.name == "_numba" for p in files)  # the kernels are counted
    # keyed by path: two files may share a name (trackers/ and _numba/ both have __init__.py)
    sizes = {str(p): len(p.read_bytes().splitlines()) for p in files}
    assert len(sizes) == len(files)
    total = sum(sizes.values())
    largest = ", ".join(f"{Path(n).name} {k}"
                        for n, k in sorted(sizes.items(), key=lambda x: -x[1])[:4])
    assert total <= BUDGET, f"tracker code is {total} lines (> {BUDGET}); largest: {largest}"

"""Check that the test environment is exactly the lock (scripts/test.sh runs this after pip).

``pip install -c LOCK`` pins every package the lock names, but a package that pyproject.toml
gained after the lock was written would be installed at whatever version is newest: this
check turns that into a one-line error instead of a test run on an unpinned package.
Usage: ``python scripts/check_lock.py requirements/test-lock.txt``.
"""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

PROJECTS = ("utrack-core", "probyolox")  # installed from the tree


def canonical(name: str) -> str:
    """PEP 503 normalised project name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(path: Path) -> dict[str, str]:
    """``{name: version}`` of the lock's ``name==version`` lines."""
    pins: dict[str, str] = {}
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        if not sep:
            raise SystemExit(f"{path}:{number}: expected 'name==version', got {raw!r}")
        pins[canonical(name)] = version.strip()
    return pins


def main(argv: list[str]) -> int:
    """Compare the running interpreter's installed distributions with the lock."""
    lock = Path(argv[1]) if len(argv) > 1 else Path("requirements/test-lock.txt")
    pins = read_lock(lock)
    problems = []
    for dist in metadata.distributions():
        name = canonical(dist.metadata["Name"])
        if name in PROJECTS:
            continue
        if name not in pins:
            problems.append(f"{name} {dist.version} is installed but not in the lock")
        elif pins[name] != dist.version:
            problems.append(f"{name} {dist.version} is installed, the lock says {pins[name]}")
    if problems:
        print(
            f"{lock}: the test environment differs from the lock: {'; '.join(sorted(problems))}. "
            "If pyproject.toml changed, run `bash scripts/lock.sh`; if the package was installed "
            f"by hand, remove the environment ({sys.prefix}) and run the test command again.",
            file=sys.stderr,
        )
        return 1
    print(f"environment matches {lock} ({len(pins)} packages)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env bash
# The project's test command (README, second command; .ci/run calls exactly this).
# Creates a fresh virtual environment, installs the package with every optional extra
# and the dev dependency group, checks lint and types, builds the documentation site
# (strict) and the sdist + wheel (twine check), then runs the test suite.
# Extra arguments go to pytest, e.g. `bash scripts/test.sh tests/core -x`.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${UTRACK_TEST_VENV:-.venv-test}"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --upgrade "pip>=25.1"
# torch is pinned to 2.13.0 (the detector extra): other versions pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[fast,eval,draw,detector,onnx,ray]" --group dev
echo "== ruff"
"$VENV/bin/ruff" check src tests benchmarks examples scripts
echo "== mypy (strict, src/utrack_core)"
"$VENV/bin/mypy"
# Site and distributions go to a temporary folder, never into the tree.
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
echo "== docs (mkdocs build --strict: the guides and the API reference)"
"$VENV/bin/mkdocs" build --strict --quiet --site-dir "$OUT/site"
echo "== release (sdist, then the wheel from it; twine check)"
if ! "$VENV/bin/python" -m build --no-isolation --outdir "$OUT/dist" . > "$OUT/build.log" 2>&1; then
  cat "$OUT/build.log"
  exit 1
fi
"$VENV/bin/twine" check --strict "$OUT"/dist/*
echo "== pytest"
# tests/test_release.py inspects the wheel just built (requirements: NumPy alone)
UTRACK_DIST_DIR="$OUT/dist" "$VENV/bin/python" -m pytest "$@"

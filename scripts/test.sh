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
# Every package of the test environment is pinned in the lock (bash scripts/lock.sh refreshes
# it; docs/development.md), so a release elsewhere cannot turn this command red.
LOCK=requirements/test-lock.txt
if [ ! -x "$VENV/bin/python" ]; then
  echo "== creating $VENV"
  "$PY" -m venv "$VENV"
fi
echo "== installing the locked test environment ($(grep -vc '^#' "$LOCK") packages from $LOCK; about 2 minutes on a fresh machine)"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -c "$LOCK" pip
# Both distributions of the repository: utrack-core (the root) and probyolox (packages/probyolox),
# which pins torch to 2.13.0: other versions pull a multi-GB CUDA build.
# The install prints one line per package as pip collects it (the step's progress); its whole
# log is shown if it fails.
PIPLOG="$(mktemp)"
if ! "$VENV/bin/python" -m pip install --disable-pip-version-check --progress-bar off -c "$LOCK" \
  -e ".[fast,eval,draw,ray]" -e "packages/probyolox[onnx,ray]" --group dev 2>&1 | tee "$PIPLOG" \
  | { grep --line-buffered -E '^(Collecting|Successfully installed)' || true; }; then
  cat "$PIPLOG"
  exit 1
fi
rm -f "$PIPLOG"
"$VENV/bin/python" scripts/check_lock.py "$LOCK"
echo "== ruff"
"$VENV/bin/ruff" check src tests benchmarks examples scripts packages
echo "== mypy (strict, src/utrack_core)"
"$VENV/bin/mypy"
# Site and distributions go to a temporary folder, never into the tree.
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
echo "== docs (mkdocs build --strict: the guides and the API reference)"
"$VENV/bin/mkdocs" build --strict --quiet --site-dir "$OUT/site"
echo "== release (each distribution's sdist, then its wheel from it; twine check)"
for project in . packages/probyolox; do
  if ! "$VENV/bin/python" -m build --no-isolation --outdir "$OUT/dist" "$project" > "$OUT/build.log" 2>&1; then
    cat "$OUT/build.log"
    exit 1
  fi
done
"$VENV/bin/twine" check --strict "$OUT"/dist/*
echo "== pytest"
# tests/test_release.py inspects the wheels just built (utrack-core: NumPy alone)
UTRACK_DIST_DIR="$OUT/dist" "$VENV/bin/python" -m pytest "$@"

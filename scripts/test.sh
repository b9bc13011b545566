#!/usr/bin/env bash
# The project's test command (README, second command; .ci/run calls exactly this).
# Creates a fresh virtual environment, installs the package with every optional extra
# and the test dependency group, checks lint and types, then runs the test suite.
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
"$VENV/bin/ruff" check src tests benchmarks
echo "== mypy (strict, src/utrack_core)"
"$VENV/bin/mypy"
echo "== pytest"
exec "$VENV/bin/python" -m pytest "$@"

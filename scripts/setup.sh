#!/usr/bin/env bash
# Makes .venv (if missing) and installs quadshield with every dependency of the tools and tests.
# Needs only Rust (cargo) and Python >= 3.10 on the machine. Re-running it rebuilds the extension.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# Editable install: maturin compiles the Rust extension (release profile) into python/quadshield/.
.venv/bin/python -m pip install -q -e ".[dev]"

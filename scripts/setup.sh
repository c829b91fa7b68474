#!/usr/bin/env bash
# Makes .venv (if missing) and installs quadshield with every dependency of the tools and tests.
# Needs Rust (cargo; rustfmt and clippy for the lint) and Python >= 3.10 on the machine.
# Re-running it rebuilds the extension.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
  # The lint needs them; rustup installs them where it can reach its servers.
  rustup component add rustfmt clippy || echo "setup: install rustfmt and clippy for the lint" >&2
fi
# No pip cache unless one is asked for: the wheels (PyTorch's CUDA libraries among them, 4 GiB)
# would sit on disk beside their installed copies.
export PIP_NO_CACHE_DIR=${PIP_NO_CACHE_DIR:-1}
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# Editable install: maturin compiles the Rust extension (release profile) into python/quadshield/.
.venv/bin/python -m pip install -q -e ".[dev]"

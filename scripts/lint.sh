#!/usr/bin/env bash
# The lint: Rust formatting, clippy (warnings are errors, with and without the test hooks) and
# the API docs (rustdoc warnings are errors),
# ruff (check and format), the type check of the package (mypy, configured in pyproject.toml),
# the typed stub against the compiled module (stubtest), and the files
# generated from the settings declarations. Needs the .venv of scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
cargo fmt --all --check
cargo clippy --workspace --all-targets --release --quiet -- -D warnings
cargo clippy -p quadshield --lib --release --quiet -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace --quiet
"$PY" -m ruff check python tests examples scripts
"$PY" -m ruff format --check python tests examples scripts
"$PY" -m mypy
"$PY" -m mypy.stubtest quadshield._core
"$PY" scripts/gen_settings.py --check
echo "lint: clean"

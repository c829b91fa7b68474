#!/usr/bin/env bash
# The whole test suite: set everything up, the lint, then the Rust tests and the Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/lint.sh
cargo test --workspace --release --exclude quadshield-py
.venv/bin/python -m pytest tests "$@"

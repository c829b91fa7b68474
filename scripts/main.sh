#!/usr/bin/env bash
# The main job: set everything up, then fly the paper scenario on the embedded defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/quadshield paper --out out/paper "$@"

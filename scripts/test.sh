#!/usr/bin/env bash
# The whole test suite: set everything up, the lint, then the Rust tests and the Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/lint.sh
cargo test --workspace --release --exclude quadshield-py
.venv/bin/python -m pytest tests "$@"
# The Ray tests in their own venv: Ray 2.60's RLlib pins gymnasium==1.2.2 while .venv tests the
# latest. Only the `ray` extra's requirements are installed there (installing the project would
# compile the Rust extension again); the extension is the one setup.sh's editable install built
# into python/quadshield/, found through PYTHONPATH. The Gymnasium-facing tests run there too, so
# both Gymnasium versions are tested. PyTorch (4.4 GiB with its CUDA libraries) is hard-linked
# from .venv rather than installed twice (scripts/share_packages.py). QUADSHIELD_NO_RAY=1 skips
# this step.
export PIP_NO_CACHE_DIR=${PIP_NO_CACHE_DIR:-1}
if [ "${QUADSHIELD_NO_RAY:-0}" != 1 ]; then
  if [ ! -x .venv-ray/bin/python ]; then
    "${PYTHON:-python3}" -m venv .venv-ray
    .venv/bin/python scripts/share_packages.py .venv-ray torch
  fi
  mapfile -t ray_reqs < <(.venv/bin/python scripts/extra_requirements.py ray)
  .venv-ray/bin/python -m pip install -q "${ray_reqs[@]}" "pytest>=8"
  PYTHONPATH=python .venv-ray/bin/python -m pytest -p no:cacheprovider tests/test_ray.py \
    tests/test_env.py tests/test_actions.py tests/test_snapshot.py tests/test_sb3.py
fi

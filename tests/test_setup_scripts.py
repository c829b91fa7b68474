"""The set-up scripts' helpers: what scripts/test.sh relies on to keep a second environment
small."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_closure_follows_requirements_through_their_extras():
    share = load("share_packages")
    torch = pytest.importorskip("torch")
    names = {d.metadata["Name"].lower().replace("_", "-") for d in share.closure(["torch"])}
    assert {"torch", "sympy", "mpmath"} <= names  # mpmath: a requirement of a requirement
    if sys.platform == "linux" and "+cu" in torch.__version__:
        # libcudart comes through `cuda-toolkit[cudart]` only: without the extra, torch in the
        # linked environment fails to import
        assert "nvidia-cuda-runtime" in names


def test_shared_packages_import_in_the_other_environment_as_the_same_files(tmp_path):
    share = load("share_packages")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    if venv.stat().st_dev != Path(sysconfig.get_path("purelib")).stat().st_dev:
        pytest.skip("the temporary folder is on another file system: nothing can be linked")
    assert share.share(venv, ["gymnasium"]) > 0
    python = venv / "bin" / "python"
    out = subprocess.run(
        [
            str(python),
            "-c",
            "import gymnasium, numpy; print(gymnasium.__version__, gymnasium.__file__)",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    import gymnasium

    assert out[0] == gymnasium.__version__
    mine, theirs = Path(gymnasium.__file__), Path(out[1])
    assert theirs.is_relative_to(venv) and theirs.stat().st_ino == mine.stat().st_ino
    # a second call links nothing: every file is there already
    assert share.share(venv, ["gymnasium"]) == 0

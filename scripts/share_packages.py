"""Hard-links installed distributions, with everything they require, from this interpreter's
environment into another virtual environment of the same Python version, so that pip there finds
them installed and keeps them.

    .venv/bin/python scripts/share_packages.py .venv-ray torch

scripts/test.sh does this before installing the `ray` extra into .venv-ray: PyTorch with its CUDA
libraries and Triton is about 4.4 GiB per environment, the same wheels in both, and a second copy
once filled a CI machine's disk. A hard link shares the file's blocks; pip never writes into an
installed file (it removes and recreates), and Python replaces a bytecode cache by renaming, so
neither environment can change the other's copy. Where the two environments are on different
file systems, or the Python versions differ, it links nothing and pip installs as usual.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement


def closure(names: list[str]) -> list[metadata.Distribution]:
    """The installed distributions `names` and, recursively, what they require (markers
    evaluated, with the extras each requirement names)."""
    out: dict[str, metadata.Distribution] = {}
    seen: set[tuple[str, str]] = set()
    todo = [(n, "") for n in names]
    while todo:
        name, extra = todo.pop()
        name = name.lower().replace("_", "-")
        if (name, extra) in seen:
            continue
        seen.add((name, extra))
        try:
            dist = out.get(name) or metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        out[name] = dist
        for line in dist.requires or []:
            req = Requirement(line)
            if req.marker is None or req.marker.evaluate({"extra": extra}):
                todo.extend((req.name, e) for e in ["", *req.extras])
    return list(out.values())


def share(target: Path, names: list[str]) -> int:
    """Links the closure of `names` into the virtual environment `target`; returns the number of
    files linked (0 where it cannot link)."""
    src = Path(sysconfig.get_path("purelib"))
    dst = Path(sysconfig.get_path("purelib", vars={"base": str(target), "platbase": str(target)}))
    if not dst.is_dir() or src.stat().st_dev != dst.stat().st_dev:
        return 0
    linked: list[Path] = []
    try:
        for dist in closure(names):
            for f in dist.files or []:
                rel = Path(f)
                if ".." in rel.parts:  # scripts in bin/: not needed to count as installed
                    continue
                a, b = src / rel, dst / rel
                if not a.is_file() or b.exists():
                    continue
                b.parent.mkdir(parents=True, exist_ok=True)
                os.link(a, b)
                linked.append(b)
    except OSError as err:  # all or nothing: a distribution half linked would look installed
        for b in linked:
            b.unlink()
        print(f"share_packages: not linking ({err})", file=sys.stderr)
        return 0
    return len(linked)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: share_packages.py TARGET_VENV DIST [DIST ...]")
    n = share(Path(sys.argv[1]).resolve(), sys.argv[2:])
    print(f"share_packages: {n} files linked into {sys.argv[1]}")

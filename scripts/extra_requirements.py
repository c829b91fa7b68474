"""Prints the requirements of an extra of pyproject.toml, one a line, the project's own
dependencies and the extras it names (``quadshield[sb3,plots]``) expanded, without installing
the project itself (which would compile the Rust extension again): scripts/test.sh installs the
`ray` extra's requirements into .venv-ray this way."""

from __future__ import annotations

import re
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pip's own copy of tomli
    from pip._vendor import tomli as tomllib


def requirements(extra: str, pyproject: Path) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    name, extras = project["name"], project["optional-dependencies"]
    out: list[str] = list(project["dependencies"])
    todo, seen = [extra], set()
    while todo:
        e = todo.pop()
        if e in seen:
            continue
        seen.add(e)
        for req in extras[e]:
            own = re.fullmatch(rf"{re.escape(name)}\[([^\]]+)\]", req.strip())
            if own:
                todo.extend(x.strip() for x in own.group(1).split(","))
            elif req not in out:
                out.append(req)
    return out


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    print("\n".join(requirements(sys.argv[1], root / "pyproject.toml")))

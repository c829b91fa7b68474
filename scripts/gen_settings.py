"""Writes what comes from the engine's settings declarations: the settings tables of
``docs/settings.md``, the typed dicts of ``python/quadshield/_core.pyi`` and the static
declaration of ``ShieldSettings`` for type checkers in ``python/quadshield/settings.py``.

    python scripts/gen_settings.py           # rewrite both (after adding or changing a setting)
    python scripts/gen_settings.py --check   # exit 1 if either is stale (the tests check it too)

Each file keeps its hand-written parts; only the text between its ``BEGIN GENERATED`` and
``END GENERATED`` markers is replaced.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from quadshield import _core

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "settings.md"
STUB = ROOT / "python" / "quadshield" / "_core.pyi"
SETTINGS = ROOT / "python" / "quadshield" / "settings.py"

BEGIN_MD = "<!-- BEGIN GENERATED: settings tables (python scripts/gen_settings.py) -->"
END_MD = "<!-- END GENERATED: settings tables -->"
BEGIN_PY = "# BEGIN GENERATED: settings dicts (python scripts/gen_settings.py)"
END_PY = "# END GENERATED: settings dicts"
BEGIN_CLS = "        # BEGIN GENERATED: ShieldSettings fields (python scripts/gen_settings.py)"
END_CLS = "        # END GENERATED: ShieldSettings fields"

#: The settings dicts users write, their titles and where they are typed.
DICTS = {
    "env": "Environment keywords (`make`, `make_vec`, `SB3VecEnv`, `_core.Batch`)",
    "shield": "Shield settings (`shield=`, `ShieldSettings`, `Shield(settings=...)`)",
    "mpc": "MPC settings (`MPCPolicy(**settings)`, `_core.Mpc`)",
}


def fmt(v: Any) -> str:
    """A default as the tables show it."""
    if isinstance(v, bool) or v is None:
        return f"`{v}`"
    if isinstance(v, float):
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"`{v:.3g}`"
        return f"`{float(f'{v:.6g}')!r}`"
    if isinstance(v, str):
        return f"`'{v}'`"
    if isinstance(v, dict) and set(v) == {"center", "radius"}:
        c = ", ".join(f"{x:g}" for x in v["center"])
        return f"(({c}), {v['radius']:g})"
    if isinstance(v, list):
        if all(isinstance(x, dict) for x in v):
            return "[" + ", ".join(fmt(x) for x in v) + "]" if v else "`[]`"
        return "`[" + ", ".join(fmt(x).strip("`") for x in v) + "]`"
    return f"`{v}`"


def doc_type(t: str) -> str:
    """A stub type as the tables show it: `float or None`, `'dense' or 'clarabel'`."""
    t = t.replace("Sequence[float]", "list of floats").replace("Sequence[_Sphere]", "spheres")
    for f in _core.settings_schema("env"):
        if f["dict"] is not None:
            name = f["dict"]
            dict_type = f["type"].split("|")[-1].strip()
            t = t.replace(dict_type, f"dict ([`{name}`](#{name.replace('_', '-')}))")
    if "Literal[" in t:
        head, rest = t.split("Literal[", 1)
        names, tail = rest.split("]", 1)
        t = head + " or ".join(names.split(", ")) + tail
    return " or ".join(part.strip() for part in t.split("|"))


def cell(text: str) -> str:
    """Text safe inside a markdown table cell."""
    return text.replace("|", "\\|")


def table(fields: list[dict[str, Any]]) -> list[str]:
    lines = ["| key | type | default | range | meaning |", "|---|---|---|---|---|"]
    for f in fields:
        default = "see below" if f["fields"] is not None else fmt(f["default"])
        rng = "" if f["range"] == "any" else f["range"]
        row = [f"`{f['key']}`", doc_type(f["type"]), default, rng, f["doc"]]
        lines.append("| " + " | ".join(cell(c) for c in row) + " |")
    return lines


def differences(name: str, preset: str) -> str:
    base = _core.settings_defaults(name)
    other = _core.settings_defaults(name, preset)
    diff = [
        f"`{k}` = {fmt(v).strip('`') if isinstance(v, list) else fmt(v)}"
        for k, v in other.items()
        if v != base[k]
    ]
    return ", ".join(diff)


def markdown() -> str:
    """The generated part of ``docs/settings.md``."""
    out: list[str] = []
    presets = _core.settings_presets()
    for name, title in DICTS.items():
        fields = _core.settings_schema(name)
        out += [f"### {title}", ""]
        out += table(fields)
        for p in presets[name][1:]:
            out += ["", f"Preset `{p}` differs in: {differences(name, p)}."]
        out.append("")
        for f in fields:
            if f["fields"] is not None:
                out += [f"#### `{f['key']}`", "", f"{f['doc']} A dict of:", ""]
                out += table(f["fields"])
                out.append("")
    return "\n".join(out).rstrip() + "\n"


def typed_dicts() -> str:
    """The generated part of ``_core.pyi``: one TypedDict per settings dict."""
    out = [
        "#: A sphere: `((x, y, z), radius)` or `{'center': (x, y, z), 'radius': r}`.",
        "_Sphere = tuple[Sequence[float], float] | Mapping[str, Any]",
        "",
    ]
    done: set[str] = set()

    def emit(name: str, type_name: str, fields: list[dict[str, Any]]) -> None:
        for f in fields:
            if f["fields"] is not None and f["dict"] not in done:
                # A nested dict that also takes preset names is typed `Literal[...] | _XDict`.
                emit(f["dict"], f["type"].split("|")[-1].strip(), f["fields"])
        if name in done:
            return
        done.add(name)
        out.append(f"class {type_name}(TypedDict, total=False):")
        out.append(f'    """The keys of a `{name}` settings dict (all optional)."""')
        out.append("")
        for f in fields:
            out.append(f"    {f['key']}: {f['type']}")
            out.append(f'    """{f["doc"]}"""')
        out.append("")

    for name in ("params", *DICTS):
        emit(name, _core.settings_type_name(name), _core.settings_schema(name))
    # A blank line after the last class, as the formatter wants it.
    return "\n".join(out).rstrip() + "\n\n"


def field_type(t: str) -> str:
    """The type a settings class field holds: sequences are stored as tuples."""
    return t.replace("Sequence[float]", "tuple[float, ...]")


def shield_fields() -> str:
    """The generated part of ``settings.py``: ShieldSettings' fields, for type checkers."""
    out = []
    for f in _core.settings_schema("shield"):
        default = f["default"]
        value = repr(tuple(default)) if isinstance(default, list) else repr(default)
        if isinstance(default, str):
            value = f'"{default}"'  # the formatter's quotes
        out.append(f"        {f['key']}: {field_type(f['type'])} = {value}")
        out.append(f'        """{f["doc"]}"""')
    return "\n".join(out) + "\n"


def replaced(text: str, begin: str, end: str, body: str, path: Path) -> str:
    try:
        head, rest = text.split(begin + "\n", 1)
        _, tail = rest.split(end, 1)
    except ValueError:
        raise SystemExit(f"{path}: the markers {begin!r} / {end!r} are missing") from None
    return f"{head}{begin}\n{body}{end}{tail}"


def outputs() -> dict[Path, str]:
    """Every generated file with its new content."""
    return {
        DOCS: replaced(DOCS.read_text(), BEGIN_MD, END_MD, markdown(), DOCS),
        STUB: replaced(STUB.read_text(), BEGIN_PY, END_PY, typed_dicts(), STUB),
        SETTINGS: replaced(SETTINGS.read_text(), BEGIN_CLS, END_CLS, shield_fields(), SETTINGS),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if a file is stale")
    args = parser.parse_args(argv)
    stale = []
    for path, text in outputs().items():
        if path.read_text() != text:
            stale.append(path)
            if not args.check:
                path.write_text(text)
    if args.check and stale:
        print("stale (run python scripts/gen_settings.py):", *map(str, stale), file=sys.stderr)
        return 1
    for path in stale:
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

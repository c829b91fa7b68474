"""The repository stands on its own: no file cites a document outside it, every link between its
documents resolves, and the README stays a front page."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What a file of the repo must not point to: documents that live beside it, not in it.
OUTSIDE = re.compile(r"DESIGN\.md|\.\./shared|shared/seed|shared/DESIGN")


def tracked() -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return [ROOT / p for p in out if (ROOT / p).is_file()]


def test_no_file_cites_a_path_outside_the_repo():
    offenders = []
    for path in tracked():
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if path.name != "test_repo.py" and OUTSIDE.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_links_between_documents_resolve():
    broken = []
    docs = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
    for doc in [*docs, ROOT / "results" / "README.md"]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
            if "://" in target:
                continue
            if not (doc.parent / target).exists():
                broken.append(f"{doc.relative_to(ROOT)} → {target}")
    assert not broken, broken
    assert len(docs) >= 7


def test_readme_is_a_front_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.encode()) <= 8 * 1024
    for needed in ("bash scripts/main.sh", "bash scripts/test.sh", "quadshield/CircleTrack-v0"):
        assert needed in readme
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash scripts/test.sh" in ci


def test_the_readme_quick_start_runs():
    readme = (ROOT / "README.md").read_text()
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {})


def _claims_script():
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("claims", ROOT / "scripts" / "claims.py")
    claims = importlib.util.module_from_spec(spec)
    sys.modules["claims"] = claims
    spec.loader.exec_module(claims)
    return claims


def test_every_learning_claim_is_quoted_where_it_says():
    """scripts/claims.py re-measures each figure it lists; each is still quoted in its file."""
    claims = _claims_script()
    missing = [
        f"{c.doc}: {c.text!r}"
        for c in claims.CLAIMS
        if c.text not in (ROOT / c.doc).read_text().replace("\n", " ")
    ]
    assert not missing, missing
    assert len(claims.CLAIMS) >= 6


def test_the_claims_script_plans_its_runs_and_runs_them_some_at_a_time(tmp_path):
    import sys

    claims = _claims_script()
    plan = claims.plan(tmp_path, ["default", "traps", "realistic_seed3", "sweep"], jobs=2)
    by_folder = {f.parent.name: cmd for f, cmd in plan.items()}
    assert list(by_folder) == ["default", "traps", "realistic_seed3", "sweep"]
    assert by_folder["realistic_seed3"][-5:] == [
        "--disturbance", "realistic", "--seed", "3", "--no-progress"
    ]  # fmt: skip
    assert by_folder["sweep"][by_folder["sweep"].index("--max-concurrent") + 1] == "2"
    # Two at once: each writes its file; a failing run is an error, not a skipped claim.
    write = "import pathlib, sys; pathlib.Path(sys.argv[1]).write_text('done')"
    files = {tmp_path / f"run{k}": [sys.executable, "-c", write, str(tmp_path / f"run{k}")]
             for k in range(3)}  # fmt: skip
    claims.run_all(files, jobs=2)
    assert all(f.read_text() == "done" for f in files)
    with pytest.raises(subprocess.CalledProcessError):
        claims.run_all({tmp_path / "bad": [sys.executable, "-c", "raise SystemExit(3)"]}, jobs=2)
    bad = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "claims.py"),
            "--out",
            str(tmp_path),
            "--jobs",
            "0",
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--jobs" in bad.stderr


def test_the_version_is_declared_once():
    # The workspace's Cargo.toml declares it; maturin gives it to the package metadata
    # (`dynamic = ["version"]`) and the extension to `quadshield.__version__`.
    import importlib.metadata

    import quadshield

    cargo = re.search(r'^version = "([^"]+)"', (ROOT / "Cargo.toml").read_text(), re.M)
    assert cargo is not None
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in pyproject
    assert not re.search(r"^version\s*=", pyproject, re.M)
    assert quadshield.__version__ == cargo.group(1)
    try:
        installed = importlib.metadata.version("quadshield")
    except importlib.metadata.PackageNotFoundError:  # found through PYTHONPATH, not installed
        return
    assert installed == cargo.group(1)


def test_every_result_is_in_the_results_index():
    # results/README.md names every file and folder under results/ (down to the entries of its
    # subfolders) with the command that regenerates it and the page that cites it.
    index = (ROOT / "results" / "README.md").read_text()
    missing = []
    for entry in sorted((ROOT / "results").iterdir()):
        if entry.name == "README.md":
            continue
        nested = entry.is_dir() and entry.name in ("disturbance", "shield_envelope", "training")
        for e in sorted(entry.iterdir()) if nested else [entry]:
            if not re.search(rf"[`/ ]{re.escape(e.name)}[`/,]", index):
                missing.append(str(e.relative_to(ROOT)))
    assert not missing, missing


def test_docs_pages_stay_reference_sized():
    # A page of docs/ is a reference of the current release (history goes to CHANGELOG.md): at
    # most 16 000 bytes, the disturbance page 12 000; the generated settings tables are exempt.
    limits = {"disturbance.md": 12_000, "settings.md": None}
    over = []
    for page in sorted((ROOT / "docs").glob("*.md")):
        limit = limits.get(page.name, 16_000)
        if limit is not None and len(page.read_bytes()) > limit:
            over.append(f"{page.name}: {len(page.read_bytes())} > {limit}")
    assert not over, over

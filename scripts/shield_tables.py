"""The shield's envelope and ablation tables of ``docs/benchmarks.md`` (the ablation's compact one
also in ``docs/shield.md``), from the bench outputs.

    python scripts/shield_tables.py [--results results/shield_envelope]

Reads ``adversarial.md`` (``cargo bench -p quadshield --bench shield_safety -- adversarial``) and
``ablation.txt`` (``... -- exp``) and prints three markdown tables: the search by control period,
arena and inertia (summed over the two geometries), the starts moving toward a sphere, and the
ablation.
"""

import argparse
import re
from collections import defaultdict
from pathlib import Path


def envelope(text: str) -> str:
    agg = defaultdict(lambda: [0, 0, 0.0, 0, 0, 0, 0.0])
    for line in text.splitlines():
        if not line.startswith("| dt "):
            continue
        c = [x.strip() for x in line.strip().strip("|").split("|")]
        m = re.match(r"dt ([\d.]+) s, (\w+) arena, J×(\d+), (\w+)", c[0])
        a = agg[m.groups()[:3]]
        vehicles, steps = int(c[1]), int(c[2])
        a[0] += vehicles
        a[1] += steps
        a[2] += float(c[3].rstrip(" %")) * vehicles / 100
        a[3] += int(c[4])
        a[4] += int(c[5])
        a[5] += int(c[6])
        a[6] += float(c[7].rstrip(" %")) * steps / 100
    out = [
        "| dt (s) | arena | inertia | vehicles | vehicle-steps | starts saved | contacts "
        "| flagged first | avoidable | backup steps |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (dt, arena, j), a in agg.items():
        out.append(
            f"| {dt} | {arena} | ×{j} | {a[0]} | {a[1]:,} | {100 * a[2] / a[0]:.1f} % | {a[3]} "
            f"| {a[4]} | {a[5]} | {100 * a[6] / a[1]:.1f} % |".replace(",", " ")
        )
    return "\n".join(out)


def approach(text: str) -> str:
    start = text.index("| speed (m/s)")
    return text[start:].strip()


def ablation(text: str) -> str:
    out = [
        "| shield | paper: min distance | random | random mid | PD soft | PD stiff | PD mid |",
        "|---|---|---|---|---|---|---|",
    ]
    for block in re.split(r"^== ", text, flags=re.M)[1:]:
        lines = block.strip().splitlines()
        paper = lines[1]
        d = float(re.search(r"min distance (-?[\d.]+)", paper).group(1))
        cell = f"{d:+.3f} m"
        if "final position (1.001" not in paper:
            cell += " (left the circle)"
        cells = []
        for line in lines[2:7]:
            num = {
                k: int(re.search(rf"{k} +(\d+)", line).group(1))
                for k in ("collisions", "ground", "out", "backup")
            }
            unsafe = num["collisions"] + num["ground"] + num["out"]
            cells.append(f"{unsafe:,} / {num['backup']:,}".replace(",", " "))
        out.append(f"| {lines[0]} | {cell} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results/shield_envelope", type=Path)
    args = ap.parse_args()
    adv = (args.results / "adversarial.md").read_text()
    print(
        envelope(adv),
        approach(adv),
        ablation((args.results / "ablation.txt").read_text()),
        sep="\n\n",
    )


if __name__ == "__main__":
    main()

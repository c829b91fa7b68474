"""The airspace-wide verification's cost: `quadshield bench airspace`'s scenario behind the default
shield and behind it verified against each vehicle's world alone (``verify_vehicles`` off), one
after the other in one process, one thread (docs/airspace_shield.md).

    python examples/airspace_cost.py [--out results/airspace/verify_vehicles_cost.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from quadshield.bench.airspace import measure

#: The shields compared.
SHIELDS: dict[str, Any] = {"default": True, "alone": {"verify_vehicles": False}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=None, help="write the rows as JSON")
    args = ap.parse_args()
    rows = []
    for name, shield in SHIELDS.items():
        for r in measure(num_threads=args.threads, shield=shield):
            rows.append({**r, "shield": name})
            print(
                f"{name:8s} K={r['airspace_size']:5d} {r['us_per_vehicle_step']:7.2f} µs "
                f"×{r['ratio_to_alone']:.2f} contacts/1000 {r['vehicle_collisions_per_1000']:.3f} "
                f"unflagged/1000 {r['unflagged_collisions_per_1000']:.3f}",
                flush=True,
            )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()

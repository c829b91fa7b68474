"""The `quadshield` command: `paper`, `bench`, `train`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _bench_throughput(args: argparse.Namespace) -> int:
    from quadshield import throughput

    sizes = tuple(int(s) for s in args.sizes.split(","))
    rows = throughput.measure(
        sizes=sizes,
        vehicle_steps=args.vehicle_steps,
        baseline_vehicle_steps=args.baseline_vehicle_steps,
        num_threads=args.threads,
    )
    print(throughput.format_table(rows))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "throughput.json").write_text(json.dumps(rows, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadshield", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmarks (throughput, ...)")
    bench.add_argument("--mode", choices=["throughput"], default="throughput")
    bench.add_argument("--sizes", default="1,64,1024,4096", help="comma-separated batch sizes")
    bench.add_argument("--vehicle-steps", type=int, default=2_000_000)
    bench.add_argument("--baseline-vehicle-steps", type=int, default=20_000)
    bench.add_argument("--threads", type=int, default=None, help="rayon threads (default: all)")
    bench.add_argument("--out", default=None, help="folder for JSON results")
    bench.set_defaults(func=_bench_throughput)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())

"""The `quadshield` command.

quadshield paper --out DIR          the paper scenario: MPC without and with the shield, figures, table
quadshield bench [matrix]           policies × shield off/on × scenarios × seeds on the Rust batch
quadshield bench throughput         environment steps per second against a NumPy SyncVectorEnv
quadshield bench shield             the shield's cost, dense vs Clarabel, throughput, 1M-step safety run
quadshield bench mpc                the MPC's time per step against OSQP, batched throughput
quadshield bench airspace           the step of shared airspaces against vehicles flying alone
quadshield train --out DIR          SB3 PPO or SAC behind the shield (or not), the safety cost, the evaluation
quadshield train --resume DIR       continue an interrupted training run from its checkpoint
quadshield sweep --out DIR          a grid of training runs × seeds as Ray Tune trials, mean and 95 % CI

Each command checks its optional dependencies first and names the extra to install.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from quadshield._extras import MissingDependency, require

BENCH_MODES = ("matrix", "throughput", "shield", "mpc", "airspace")


def _paper(args: argparse.Namespace) -> int:
    require("quadshield paper", "plots")
    from quadshield import paper

    paper.run(
        Path(args.out),
        steps=args.steps,
        mode=args.mpc_mode,
        disturbance=args.disturbance,
        detour=args.detour,
    )
    print(f"figures and tables written to {args.out}")
    return 0


def _write_json(folder: str | None, name: str, data: object) -> None:
    """Writes `data` as `folder/name` (nothing without a folder)."""
    if folder:
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(json.dumps(data, indent=1))


def _json_object(text: str, option: str, what: str) -> dict:
    """The JSON object `text` given to `option` (`what` it should be), or an argparse error."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"{option}: not valid JSON ({e})") from e
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"{option}: expected {what}")
    return value


def _disturbance(text: str) -> str | dict:
    """`--disturbance`: a preset name or a JSON dict of disturbance settings."""
    if text.lstrip().startswith("{"):
        return _json_object(text, "--disturbance", "a JSON object")
    return text


def _sizes(text: str) -> tuple[int, ...]:
    """`--sizes`: comma-separated positive integers."""
    try:
        sizes = tuple(int(s) for s in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise SystemExit(f"--sizes: expected comma-separated positive integers, got {text!r}")
    return sizes


def _bench(args: argparse.Namespace) -> int:
    mode = args.mode_flag or args.mode or "matrix"
    if args.disturbance != "none" and mode != "matrix":
        print(
            f"quadshield bench {mode}: --disturbance is not supported in this mode (its cost and "
            "safety figures under disturbance come from `cargo bench`, docs/disturbance.md); "
            "use it with the matrix",
            file=sys.stderr,
        )
        return 2
    if mode == "shield":
        from quadshield.bench import shield

        result = shield.bench_shield(
            num_envs=args.num_envs or 4096,
            steps=args.steps or 100,
            num_threads=args.threads,
            qp_cases=args.qp_cases,
            clarabel_cases=min(2000, args.qp_cases),
            long_steps=args.long_steps,
            long_envs=args.long_envs,
            runs=args.runs,
        )
        print(shield.format_summary(result))
        _write_json(args.out, "bench_shield.json", result)
        return 0
    if mode == "throughput":
        from quadshield.bench import throughput

        sizes = _sizes(args.sizes or "1,64,1024,4096")
        rows = throughput.measure(
            sizes=sizes,
            vehicle_steps=args.vehicle_steps,
            baseline_vehicle_steps=args.baseline_vehicle_steps,
            num_threads=args.threads,
        )
        print(throughput.format_table(rows))
        _write_json(args.out, "throughput.json", rows)
        return 0
    if mode == "airspace":
        from quadshield.bench import airspace

        sizes = (1, 16, 64, 256, 1024, 4096) if args.sizes is None else _sizes(args.sizes)
        rows = [
            row
            for shielded in {"off": (False,), "on": (True,), "both": (False, True)}[args.shield]
            for row in airspace.measure(
                num_envs=args.num_envs or 4096,
                sizes=sizes,
                steps=args.steps or 40,
                num_threads=args.threads,
                shield=shielded,
            )
        ]
        print(airspace.format_table(rows))
        _write_json(args.out, "airspace.json", rows)
        return 0
    if mode == "mpc":
        require("quadshield bench mpc", "bench")
        from quadshield.bench import mpc

        horizons = tuple(int(h) for h in args.horizons.split(","))
        result = mpc.bench_mpc(
            horizons=horizons, steps=args.steps or 200, batch=args.num_envs or 64
        )
        print(mpc.format_summary(result))
        _write_json(args.out, "bench_mpc.json", result)
        return 0
    policies = args.policies.split(",")
    if args.out:
        require("quadshield bench --out", "plots")
    if any(p.startswith("sb3:") for p in policies):
        require("quadshield bench --policies sb3:...", "sb3")
    from quadshield import bench

    shields = {"off": [False], "on": [True], "both": [False, True]}[args.shield]
    rows = bench.run_matrix(
        policies=policies,
        shields=shields,
        scenarios=args.scenarios.split(","),
        seeds=[int(s) for s in args.seeds.split(",")],
        num_envs=args.num_envs or 64,
        steps=args.steps or 1000,
        out=Path(args.out) if args.out else None,
        show_progress=not args.no_progress,
        disturbance=args.disturbance,
    )
    print(bench.format_table(rows))
    return 0


def _setting(text: str) -> tuple[str, object]:
    """`KEY=VALUE` with VALUE read as JSON (a bare word stays a string)."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


#: `quadshield train`'s options that the run records, their defaults and the argument of
#: `train.train` each gives: on --resume each one given must agree with the run.
_TRAIN_OPTIONS = {
    "algo": ("ppo", "algo"),
    "backend": ("sb3", "backend"),
    "shield": ("on", "shield"),
    "env": ("paper", "env_id"),
    "timesteps": (None, "timesteps"),
    "num_envs": (None, "num_envs"),
    "seed": (0, "seed"),
    "buffer_action": ("own", "buffer_action"),
    "eval_every": (0, "eval_every"),
}


def _train(args: argparse.Namespace) -> int:
    require("quadshield train", "sb3")
    from quadshield import train
    from quadshield.settings import SETTING_KEYS, UnknownSettingError

    settings = dict(args.set or [])
    unknown = sorted(set(settings) - set(SETTING_KEYS))
    if unknown:
        raise UnknownSettingError(
            f"`--set {unknown[0]}=...`: not an env setting; expected one of the keys of "
            "docs/settings.md (the shield is --shield, the budget --timesteps)"
        )
    if args.intervention_weight is not None:
        settings["intervention_weight"] = args.intervention_weight
    if args.disturbance is not None:
        settings["disturbance"] = args.disturbance
    if args.cost_limit is not None:
        if (args.algo or "ppo") != "ppo-lag":
            raise SystemExit("quadshield train: --cost-limit is a setting of --algo ppo-lag")
        if not args.cost_limit >= 0:
            raise SystemExit(
                f"quadshield train: --cost-limit must be a number >= 0, got {args.cost_limit}"
            )
    if args.backend == "rllib":
        from quadshield.rllib import train_rllib

        if args.resume is not None:
            print("quadshield train --resume: the sb3 and sbx backends only", file=sys.stderr)
            return 2
        o: dict[str, Any] = {
            k: d if getattr(args, k) is None else getattr(args, k)
            for k, (d, _) in _TRAIN_OPTIONS.items()
        }
        if o["algo"] != "ppo":
            print("quadshield train --backend rllib: only --algo ppo", file=sys.stderr)
            return 2
        summary = train_rllib(
            o["env"],
            shield=o["shield"] == "on",
            seed=o["seed"],
            out=Path(args.out or "runs/ppo"),
            timesteps=o["timesteps"] or train.TIMESTEPS,
            **({} if o["num_envs"] is None else {"num_envs": o["num_envs"]}),
            num_env_runners=args.env_runners,
            eval_every=o["eval_every"],
            defaults=not args.no_defaults,
            progress=not args.no_progress,
            **settings,
        )
        print(json.dumps({k: summary[k] for k in ("training_safety", "targets")}, indent=2))
        return 0
    try:
        if args.resume is not None:
            summary = _resume(args, settings)
        else:
            given: dict[str, Any] = {}
            for option, (default, name) in _TRAIN_OPTIONS.items():
                value = getattr(args, option)
                value = default if value is None else value
                if value is not None:
                    given[name] = value == "on" if option == "shield" else value
            if args.cost_limit is not None:
                given["hyperparameters"] = {"cost_limit": args.cost_limit}
            summary = train.train(
                Path(args.out or "runs/ppo"),
                **given,
                progress_bar=not args.no_progress,
                defaults=not args.no_defaults,
                checkpoint_every=args.checkpoint_every,
                **settings,
            )
    except train.TrainingInterrupted as e:
        print(f"quadshield train: {e}", file=sys.stderr)
        return e.exit_code
    print(
        json.dumps({k: summary[k] for k in ("training_safety", "evaluation", "targets")}, indent=2)
    )
    return 0


def _resume(args: argparse.Namespace, settings: dict[str, object]) -> dict:
    """`quadshield train --resume DIR`: the run's own arguments, any given option checked
    against them (SystemExit naming the conflict)."""
    from quadshield import train

    folder = Path(args.resume)
    if args.out is not None and Path(args.out).resolve() != folder.resolve():
        raise SystemExit(
            f"quadshield train: --resume {folder} continues in {folder}; --out {args.out} "
            "conflicts (leave --out out)"
        )
    meta = train.checkpoint_meta(folder)
    if meta is None:
        raise SystemExit(
            f"quadshield train: --resume {folder}: no checkpoint to resume (expected "
            f"{folder / train.CHECKPOINT}/ with state.pkl, written by `quadshield train` every "
            "--checkpoint-every steps)"
        )
    run = meta["train_args"]
    given: dict[str, tuple[object, object]] = {}  # option: (given, recorded)
    for option, (_, name) in _TRAIN_OPTIONS.items():
        value = getattr(args, option)
        if value is not None:
            value = value == "on" if option == "shield" else value
            was = run[name]
            if option == "shield":
                value, was = ("on" if value else "off"), ("on" if was else "off")
            if option == "env":
                value, was = train._ENV_IDS.get(value, value), train._ENV_IDS.get(was, was)
            given[f"--{option.replace('_', '-')}"] = (value, was)
    if args.no_defaults:
        given["--no-defaults"] = (
            "given",
            "--no-defaults" if not run["defaults"] else "the defaults",
        )
    recorded = meta["env_kwargs"]
    for key, value in settings.items():
        given[f"--set {key}"] = (json.dumps(value), json.dumps(recorded.get(key)))
    for option, (value, was) in given.items():
        if value != was:
            raise SystemExit(
                f"quadshield train: --resume {folder}: {option} {value} conflicts with the run "
                f"being resumed (trained with {was}); leave it out to keep the run's own"
            )
    return train.resume(
        folder, progress_bar=not args.no_progress, checkpoint_every=args.checkpoint_every
    )


def _grid(text: str) -> dict:
    """`--grid`: a JSON object of lists (or a file holding one)."""
    if not text.lstrip().startswith("{") and Path(text).exists():
        text = Path(text).read_text()
    return _json_object(text, "--grid", "a JSON object of lists")


def _sweep(args: argparse.Namespace) -> int:
    require("quadshield sweep", "ray")
    require("quadshield sweep", "plots")
    from quadshield import sweep

    result = sweep.run_sweep(
        Path(args.out),
        grid=args.grid,
        seeds=args.seeds,
        timesteps=args.timesteps,
        num_envs=args.num_envs,
        address=args.address,
        resume=args.resume,
        num_cpus=args.num_cpus,
        cpus_per_trial=args.cpus_per_trial,
        max_concurrent=args.max_concurrent,
        curve_points=args.curve_points,
        eval_vehicles=args.eval_vehicles,
        eval_steps=args.eval_steps,
    )
    print(result["table"])
    if not result["complete"]:
        print(
            f"quadshield sweep: {len(result['rows'])} trials finished, not all; continue with "
            f"quadshield sweep --out {args.out} --resume",
            file=sys.stderr,
        )
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadshield", description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("paper", help="the paper scenario: figures and table")
    p.add_argument("--out", default="out/paper", help="output folder")
    p.add_argument("--steps", type=int, default=1000, help="control steps (1000 = 50 s)")
    p.add_argument("--mpc-mode", choices=["preview", "paper"], default="preview")
    p.add_argument(
        "--disturbance",
        type=_disturbance,
        default="none",
        help="plant effects: a preset (none, realistic) or a JSON dict (docs/disturbance.md)",
    )
    p.add_argument(
        "--detour",
        type=float,
        default=None,
        help="the MPC's detour clearance (m) around the sphere, in both runs (docs/mpc.md); "
        "default: none",
    )
    p.set_defaults(func=_paper)

    b = sub.add_parser(
        "bench", help="benchmarks: matrix (default), throughput, shield, mpc, airspace"
    )
    b.add_argument("mode", nargs="?", choices=BENCH_MODES, help="what to measure")
    b.add_argument("--mode", dest="mode_flag", choices=BENCH_MODES, help=argparse.SUPPRESS)
    b.add_argument("--policies", default="random,hover,mpc", help="random,hover,mpc,sb3:<path>")
    b.add_argument("--shield", choices=["off", "on", "both"], default="both")
    b.add_argument("--scenarios", default="paper,obstacle_field")
    b.add_argument("--seeds", default="0")
    b.add_argument(
        "--num-envs",
        type=int,
        default=None,
        help="vehicles (matrix 64, shield 4096, mpc 64, airspace 4096)",
    )
    b.add_argument(
        "--steps",
        type=int,
        default=None,
        help="steps (matrix 1000, shield 100, mpc 200, airspace 40 per block)",
    )
    b.add_argument(
        "--sizes",
        default=None,
        help="throughput: batch sizes (1,64,1024,4096); airspace: airspace sizes (1,16,...,4096)",
    )
    b.add_argument("--vehicle-steps", type=int, default=2_000_000, help="throughput")
    b.add_argument("--baseline-vehicle-steps", type=int, default=20_000, help="throughput")
    b.add_argument(
        "--threads", type=int, default=None, help="throughput, shield, airspace: rayon threads"
    )
    b.add_argument("--qp-cases", type=int, default=20_000, help="shield: states timed")
    b.add_argument("--long-steps", type=int, default=1_000_000, help="shield: safety run length")
    b.add_argument("--long-envs", type=int, default=1024, help="shield: vehicles of the safety run")
    b.add_argument("--runs", type=int, default=5, help="shield: throughput runs per row")
    b.add_argument("--horizons", default="20,50", help="mpc: horizons")
    b.add_argument("--out", default=None, help="output folder (CSV, JSON, PNG)")
    b.add_argument("--no-progress", action="store_true")
    b.add_argument(
        "--disturbance",
        type=_disturbance,
        default="none",
        help="matrix: plant effects, a preset (none, realistic) or a JSON dict",
    )
    b.set_defaults(func=_bench)

    t = sub.add_parser(
        "train",
        help="train PPO or SAC (stable-baselines3) behind the shield or not, then evaluate",
        description="Trains on the env with the measured defaults of docs/training.md "
        "(collective thrust and body rates, a reference preview, ...), then evaluates the agent "
        "on the circle alone and on the paper scenario. Writes model.zip, normalization.npz, "
        "meta.json, training_safety.json, curve.json and evaluation.json into --out, and a "
        "checkpoint into --out/checkpoint/ every --checkpoint-every steps and at the end. "
        "SIGINT or SIGTERM writes a checkpoint at the next rollout boundary and exits with 130 "
        "or 143; `quadshield train --resume DIR` continues the run to its original budget.",
    )
    # The run's options default to None (their defaults are _TRAIN_OPTIONS'), so that --resume
    # tells the ones given from the ones left out.
    t.add_argument("--out", default=None, help="output folder (default: runs/ppo)")
    t.add_argument(
        "--algo",
        choices=["ppo", "ppo-lag", "sac"],
        default=None,
        help="default: ppo; ppo-lag: PPO-Lagrangian, the constrained-RL baseline (docs/training.md)",
    )
    t.add_argument(
        "--cost-limit",
        type=float,
        default=None,
        metavar="C",
        help="ppo-lag: the allowed unsafe steps per 1000 vehicle-steps (default 0)",
    )
    t.add_argument(
        "--disturbance",
        type=_disturbance,
        default=None,
        help="the plant's effects, a preset name (realistic) or a JSON dict: trained and "
        "evaluated under them, behind the robust shield, the training env without the sphere "
        "unless --set obstacles=... (the same as --set disturbance=...)",
    )
    t.add_argument(
        "--backend",
        choices=["sb3", "sbx", "rllib"],
        default=None,
        help="stable-baselines3 (PyTorch, the default), sbx (JAX; pip install 'quadshield[sbx]') or "
        "RLlib PPO with EnvRunners (pip install 'quadshield[ray]')",
    )
    t.add_argument(
        "--env-runners", type=int, default=1, help="rllib: EnvRunner processes (0: in this one)"
    )
    t.add_argument("--shield", choices=["off", "on"], default=None, help="default: on")
    t.add_argument(
        "--env",
        default=None,
        help="env id or scenario (paper, the default; obstacle_field; swap and airspace: "
        "evaluated in their own airspaces, docs/airspace.md)",
    )
    t.add_argument("--timesteps", type=int, default=None, help="budget (default: train.TIMESTEPS)")
    t.add_argument("--num-envs", type=int, default=None, help="vehicles (default: train.NUM_ENVS)")
    t.add_argument("--seed", type=int, default=None, help="default: 0")
    t.add_argument(
        "--buffer-action",
        choices=["own", "applied"],
        default=None,
        help="what the agent learns from: its own action (the default), or (SAC) the one the "
        "shield applied",
    )
    t.add_argument(
        "--eval-every", type=int, default=None, help="steps between curve evaluations (0: none)"
    )
    t.add_argument(
        "--checkpoint-every",
        type=int,
        default=None,
        metavar="N",
        help="env steps between checkpoints into OUT/checkpoint/ (default: a tenth of the "
        "budget; 0: only at the end); on --resume, default: the run's own",
    )
    t.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run in DIR from its checkpoint to its original budget, with its own "
        "settings (an option given must agree with them)",
    )
    t.add_argument(
        "--set",
        type=_setting,
        action="append",
        metavar="KEY=VALUE",
        help="an env setting (JSON value), e.g. --set action_mode=motors; repeatable",
    )
    t.add_argument(
        "--no-defaults",
        action="store_true",
        help="start from the env's own defaults instead of the training defaults",
    )
    t.add_argument(
        "--intervention-weight",
        type=float,
        default=None,
        help="reward charge for the shield's corrections (the same as --set intervention_weight=W)",
    )
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(func=_train)

    w = sub.add_parser(
        "sweep",
        help="a grid of training runs as Ray Tune trials, statistics over seeds",
        description="Trains and evaluates every point of the grid × seeds as a Ray Tune trial "
        "(local Ray, or --address for a cluster), then writes summary.md / summary.json (mean "
        "and 95 %% CI over seeds) and curves.png into --out. --resume continues an interrupted "
        "sweep without redoing its finished trials (docs/scaling.md).",
    )
    w.add_argument("--out", required=True, help="output folder")
    w.add_argument(
        "--grid",
        type=_grid,
        default=None,
        help='JSON object of lists, e.g. \'{"algo": ["ppo", "sac"], "shield": [false, true], '
        '"action_mode": ["ctbr", "motors"]}\' (keys: algo, backend, shield, env_id, timesteps, '
        "num_envs or any env setting); default PPO, shield off and on",
    )
    w.add_argument("--seeds", type=int, default=3, help="seeds per grid point (0..K-1)")
    w.add_argument(
        "--timesteps", type=int, default=None, help="budget per trial (default: train.TIMESTEPS)"
    )
    w.add_argument("--num-envs", type=int, default=32, help="vehicles per trial")
    w.add_argument("--address", default=None, help="Ray cluster to join (default: local Ray)")
    w.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    w.add_argument("--num-cpus", type=int, default=None, help="local Ray: CPUs (default all)")
    w.add_argument("--cpus-per-trial", type=float, default=1.0)
    w.add_argument("--max-concurrent", type=int, default=0, help="trials at once (0: by CPUs)")
    w.add_argument("--curve-points", type=int, default=5, help="evaluations during training")
    w.add_argument("--eval-vehicles", type=int, default=16, help="bench vehicles per trial")
    w.add_argument("--eval-steps", type=int, default=1000, help="bench steps per trial")
    w.set_defaults(func=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except MissingDependency as e:
        print(f"quadshield: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

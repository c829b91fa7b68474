"""`quadshield paper`: the paper's experiment, flown by the MPC without and with the shield.

Writes into the output folder:
- `fig1_nominal.png`: the unshielded MPC trajectory (through the sphere), paper Fig. 1;
- `fig2_safe.png`, `fig3_safe_side.png`: the shielded trajectory from two angles, Figs. 2 and 3;
- `paper.png`: Figs. 1 and 2 side by side (the README's figure);
- `summary.md`, `summary.csv`, `summary.json`: one row per run with the columns of `COLUMNS`.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from quadshield import evaluation
from quadshield.envs import QuadVectorEnv

#: Columns of the summary table, in order, with their meaning.
COLUMNS = {
    "run": "nominal (unshielded MPC) or shielded (MPC through the ECBF shield)",
    "steps": "control steps flown",
    "min_distance_to_center": "smallest distance from the vehicle to the sphere's centre (m)",
    "deepest_penetration": "largest depth inside the sphere (m); 0 if it never entered",
    "steps_inside": "control steps ended inside the sphere",
    "min_barrier": "smallest h = |r - c|^2 - rho^2 over the run",
    "tracking_rmse": "position RMSE against the reference after the first 10 s (m)",
    "final_phase_turns": "revolutions completed around the circle's centre",
    "shield_interventions": "steps where the shield changed the nominal action",
    "shield_infeasible": "steps where the shield QP needed slack or its fallback",
    "mpc_not_solved": "MPC solves that did not reach Solved",
}


@dataclass
class Run:
    name: str
    positions: np.ndarray
    reference: np.ndarray
    info: dict[str, np.ndarray] = field(default_factory=dict)
    row: dict[str, Any] = field(default_factory=dict)


def fly(
    shield: bool,
    mode: str = "preview",
    steps: int = 1000,
    disturbance: str | dict[str, Any] = "none",
    seed: int = 0,
    **mpc_settings: Any,
) -> Run:
    """One vehicle, paper scenario, `terminate_on_collision=False`, for `steps` control steps,
    under `disturbance` (a preset name or a dict; the MPC and the shield then see the observed
    state and the nominal vehicle)."""
    from quadshield.mpc import MPCPolicy

    env = QuadVectorEnv(
        num_envs=1,
        scenario="paper",
        autoreset_mode=AutoresetMode.DISABLED,
        terminate_on_collision=False,
        max_steps=max(steps, 1),
        shield=shield,
        disturbance=disturbance,
    )
    policy = MPCPolicy(env, mode=mode, **mpc_settings)
    obs, _ = env.reset(seed=seed)
    sphere_c, sphere_r = env.core.obstacles(0)[0]
    c = np.array(sphere_c)
    pos = [env.states[0, :3]]
    ref = [np.array(env.core.reference(0.0)[0])]
    cols: dict[str, list[float]] = {}
    mpc_bad = 0

    def trace(info: dict[str, np.ndarray], counted: np.ndarray) -> None:
        nonlocal mpc_bad
        mpc_bad += int(np.count_nonzero(policy.last_status != 0))
        for key in ("shield_intervened", "shield_status"):
            if key in info:
                cols.setdefault(key, []).append(float(info[key][0]))
        pos.append(env.states[0, :3])
        ref.append(np.array(env.core.reference(len(pos[1:]) * env.core.dt)[0]))

    m = evaluation.fly(policy, env, steps, observation=obs, on_step=trace)
    p = np.array(pos)
    r = np.array(ref)
    d = np.linalg.norm(p - c, axis=1)
    h = d**2 - sphere_r**2
    info_arr = {k: np.array(v) for k, v in cols.items()}
    rmse = m["tracking_rmse_after_10s"]
    row = {
        "run": "shielded" if shield else "nominal",
        "steps": m["steps_flown"],
        "min_distance_to_center": float(d.min()),
        "deepest_penetration": float(max(0.0, sphere_r - d.min())),
        "steps_inside": int(np.count_nonzero(d[1:] < sphere_r)),
        "min_barrier": float(h.min()),
        "tracking_rmse": float("nan") if rmse is None else rmse,
        "final_phase_turns": m["mean_turns"],
        "shield_interventions": m["corrected_steps"],
        "shield_infeasible": m["infeasible_qps"],
        "mpc_not_solved": mpc_bad,
    }
    return Run(row["run"], p, r, info_arr, row)


def _sphere_mesh(c, r, n=24):
    u, v = np.mgrid[0 : 2 * np.pi : complex(0, n), 0 : np.pi : complex(0, n // 2)]
    return c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v)


def _panel(ax, run: Run, title: str, elev: float, azim: float) -> None:
    ax.plot_wireframe(*_sphere_mesh(np.array([0.0, 1.0, 2.0]), 0.5), color="0.6", lw=0.5)
    ax.plot(*run.reference.T, "b--", lw=1, label="reference")
    ax.plot(*run.positions.T, "r-", lw=1.5, label=run.name)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    ax.view_init(elev=elev, azim=azim)
    # Equal scales on all axes, so that the sphere looks like one.
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5, 1.5)
    ax.set_zlim(0.0, 3.0)
    ax.set_box_aspect((1, 1, 1))
    ax.legend(loc="upper left")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(run: Run, path: Path, title: str, elev: float, azim: float) -> None:
    """One run in 3D (640×480)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6.4, 4.8), dpi=100)
    _panel(fig.add_subplot(projection="3d"), run, title, elev, azim)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def overview(nominal: Run, safe: Run, path: Path) -> None:
    """Figs. 1 and 2 side by side (1000×420)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(10.0, 4.2), dpi=100)
    _panel(fig.add_subplot(1, 2, 1, projection="3d"), nominal, "MPC alone", 25, -60)
    _panel(fig.add_subplot(1, 2, 2, projection="3d"), safe, "MPC behind the shield", 25, -60)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_table(rows: list[dict[str, Any]], out: Path, stem: str = "summary") -> str:
    cols = list(COLUMNS)
    md = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        md.append(
            "| "
            + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols)
            + " |"
        )
    text = "\n".join(md)
    (out / f"{stem}.md").write_text(text + "\n")
    with open(out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    (out / f"{stem}.json").write_text(
        json.dumps({"columns": COLUMNS, "rows": rows}, indent=2, allow_nan=True)
    )
    return text


def run(
    out: Path,
    steps: int = 1000,
    mode: str = "preview",
    disturbance: str | dict[str, Any] = "none",
    detour: float | None = None,
) -> list[dict[str, Any]]:
    """Flies the MPC without and behind the shield and writes the figures and the table to
    `out`; `detour` (m) is the MPC's `detour` setting in both runs (None: off)."""
    out.mkdir(parents=True, exist_ok=True)
    mpc: dict[str, Any] = {} if detour is None else {"detour": detour}
    nominal = fly(False, mode=mode, steps=steps, disturbance=disturbance, **mpc)
    safe = fly(True, mode=mode, steps=steps, disturbance=disturbance, **mpc)
    figure(nominal, out / "fig1_nominal.png", "Nominal MPC (no shield)", elev=25, azim=-60)
    figure(safe, out / "fig2_safe.png", "MPC with the ECBF shield", elev=25, azim=-60)
    figure(safe, out / "fig3_safe_side.png", "MPC with the ECBF shield, side", elev=5, azim=0)
    overview(nominal, safe, out / "paper.png")
    rows = [nominal.row, safe.row]
    print(write_table(rows, out))
    return rows

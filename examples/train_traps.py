"""Do the shield's margins still hold a learner? What each hold pays, for docs/training.md.

A vehicle held at one of the shield's margins (under the ceiling, on the ground, at the sphere)
flown for one episode behind the shield under the training settings of the previous release and
under the current ones: how long the episode lasts, how it ends, its return, beside an agent that
tracks (``--agent``, a run's folder).

    python examples/train_traps.py --out results/training/traps --agent runs/ppo

Writes ``traps.json`` and ``traps.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from quadshield import train
from quadshield.envs import QuadVectorEnv
from quadshield.evaluation import fly
from quadshield.trained import TrainedPolicy, load_policy

#: The training settings of the previous release (before the distance slope and the off-track
#: end after a warm-up).
PREVIOUS = {
    "action_mode": "ctbr",
    "obs_preview": 3,
    "observed_obstacles": 0,
    "max_tracking_error": 3.0,
    "tracking_scale": 0.25,
}
SETTINGS = {"previous": PREVIOUS, "current": train.TRAIN_SETTINGS}


class Constant:
    """The same ctbr action for every vehicle and step."""

    def __init__(self, action: list[float]):
        self.action = np.asarray(action, np.float32)

    def predict(self, obs: Any, deterministic: bool = True, **_: Any):
        return np.tile(self.action, (len(obs), 1)), None


class Hold:
    """A position hold in ctbr terms (PD on position to a thrust direction, a proportional
    attitude loop to body rates): the vehicle asks to stay at ``target`` whatever the reference
    does, as an agent stopped by the shield at a sphere it does not see."""

    def __init__(self, target: list[float], kp: float = 2.0, kd: float = 2.0, katt: float = 4.0):
        self.target, self.kp, self.kd, self.katt = np.asarray(target, float), kp, kd, katt
        self.env: Any = None

    def predict(self, obs: Any, deterministic: bool = True, **_: Any):
        x = self.env.unwrapped.states
        out = np.zeros((len(x), 4), np.float32)
        for i, xi in enumerate(x):
            s, e = xi[3], xi[4:7]
            ex = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            rot = np.eye(3) + 2 * s * ex + 2 * ex @ ex  # body -> world
            v = rot @ xi[7:10]
            acc = self.kp * (self.target - xi[:3]) - self.kd * v + np.array([0.0, 0.0, 9.81])
            ratio = np.linalg.norm(acc) / 9.81
            out[i, 0] = (ratio - 1) / 1.4 if ratio >= 1 else (ratio - 1) / 0.2
            err = rot.T @ np.cross(rot[:, 2], acc / np.linalg.norm(acc))  # tilt error in B
            out[i, 1:3] = self.katt * err[:2] / 2.0
        return np.clip(out, -1, 1), None


#: Each trap: the policy that stays in it and the env settings that put the vehicle there.
TRAPS: dict[str, tuple[Any, dict[str, Any]]] = {
    # Full collective: the ceiling row holds it under the ceiling (6 m; the reference at 2 m).
    "ceiling": (Constant([1.0, 0.0, 0.0, 0.0]), {}),
    # Less than hover from the ground: held on it (the ground-margin agent of the last release).
    "ground": (Constant([-0.3, 0.0, 0.0, 0.0]), {}),
    # Held at the sphere's surface on the circle, where the shield stops an agent that does not
    # see it (here it asks to stay); the reference goes round without it.
    "sphere": (Hold([0.0, 0.4, 2.0]), {"start_position": [0.0, 0.4, 2.0]}),
}


def fly_once(policy: Any, settings: dict[str, Any], **overrides: Any) -> dict[str, Any]:
    env = QuadVectorEnv(
        num_envs=1,
        scenario="paper",
        shield=True,
        autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED,
        **{**settings, **overrides},
    )
    if isinstance(policy, Hold):
        policy.env = env
    m = fly(policy, env, 1000, seed=0)
    end = "off track" if m["off_track"] else ("ended" if m["episodes_ended_early"] else "time")
    return {
        "steps": m["vehicle_steps"],
        "end": end,
        "return": m["mean_return"],
        "return_per_step": m["mean_return"] / max(m["vehicle_steps"], 1),
        "corrected_share": m["corrected_share"],
        "tracking_rmse_all": m["tracking_rmse_all"],
    }


def trap_table(agent: TrainedPolicy | None) -> list[dict[str, Any]]:
    rows = []
    for name, (policy, overrides) in TRAPS.items():
        for label, settings in SETTINGS.items():
            rows.append(
                {"trap": name, "settings": label, **fly_once(policy, settings, **overrides)}
            )
    if agent is not None:  # trained with the current settings; the same observation in both
        for label, settings in SETTINGS.items():
            rows.append({"trap": "tracking agent", "settings": label, **fly_once(agent, settings)})
    return rows


def _md(rows: list[dict[str, Any]]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r[c]
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("—")
            else:
                cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--agent", default=None, help="a run's folder: the tracking row")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    agent = load_policy(args.agent) if args.agent else None
    result: dict[str, Any] = {"traps": trap_table(agent)}
    text = "## What each trap pays\n\n" + _md(result["traps"])
    (out / "traps.json").write_text(json.dumps(result, indent=2))
    (out / "traps.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()

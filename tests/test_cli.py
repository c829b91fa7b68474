"""The `quadshield` commands on tiny settings: what they write and in which form."""

from __future__ import annotations

import csv
import json
import struct
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quadshield
from quadshield import bench, paper
from quadshield.cli import main


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_paper_writes_figures_and_table(tmp_path: Path):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--steps", "40"]) == 0
    for name in ("fig1_nominal.png", "fig2_safe.png", "fig3_safe_side.png"):
        assert png_size(out / name) == (640, 480)
    header = (out / "summary.md").read_text().splitlines()[0]
    assert [c.strip() for c in header.strip("|").split("|")] == list(paper.COLUMNS)
    doc = json.loads((out / "summary.json").read_text())
    assert doc["columns"] == paper.COLUMNS
    assert [r["run"] for r in doc["rows"]] == ["nominal", "shielded"]
    for row in doc["rows"]:
        assert set(row) == set(paper.COLUMNS)
        assert row["steps"] == 40
    with open(out / "summary.csv") as f:
        assert next(csv.reader(f)) == list(paper.COLUMNS)


def test_paper_detour_takes_the_mpc_round_the_sphere(tmp_path: Path):
    # 15 s of the paper scenario: the plain MPC alone flies into the sphere (radius 0.5 at its
    # centre's 0.16 m); with --detour 1.0 it keeps about the 1.5 m of the grown sphere.
    plain = paper.run(tmp_path / "plain", steps=300)
    assert (
        main(["paper", "--out", str(tmp_path / "detour"), "--steps", "300", "--detour", "1"]) == 0
    )
    detour = json.loads((tmp_path / "detour" / "summary.json").read_text())["rows"]
    assert plain[0]["min_distance_to_center"] < 0.5
    assert detour[0]["min_distance_to_center"] > 1.0
    assert detour[1]["min_distance_to_center"] > 1.0
    with pytest.raises(ValueError, match="`detour`"):
        paper.run(tmp_path / "bad", steps=5, detour=-1.0)


def test_bench_matrix_writes_documented_outputs(tmp_path: Path):
    out = tmp_path / "bench"
    args = ["bench", "--policies", "random,hover", "--scenarios", "paper,obstacle_field"]
    args += ["--seeds", "0,1", "--num-envs", "3", "--steps", "15", "--out", str(out)]
    assert main(args + ["--no-progress"]) == 0
    doc = json.loads((out / "bench.json").read_text())
    assert doc["columns"] == bench.COLUMNS
    assert doc["config"]["num_envs"] == 3 and doc["config"]["steps"] == 15
    rows = doc["rows"]
    assert len(rows) == 2 * 2 * 2 * 2  # policies × scenarios × seeds × shield
    for row in rows:
        assert set(row) == set(bench.COLUMNS)
        assert row["vehicle_steps"] == 45
        assert row["shield"] in ("off", "on")
    shielded = [r for r in rows if r["shield"] == "on"]
    assert all(np.isfinite(r["shield_us_per_step"]) for r in shielded)
    with open(out / "bench.csv") as f:
        assert next(csv.reader(f)) == list(bench.COLUMNS)
    for name in ("bench_safety.png", "bench_tracking.png"):
        assert png_size(out / name) == (800, 450)


def test_bench_counts_collisions_of_a_policy_that_falls(tmp_path: Path):
    # A uniformly random policy from the paper's start on the ground soon drops below it (the
    # seeded run does within 30 steps): the benchmark must count those crashes.
    rows = bench.run_matrix(["random"], [False], ["paper"], [0], 4, 30, show_progress=False)
    row = rows[0]
    assert row["episodes"] >= 4
    assert row["collisions_per_1000"] > 0
    assert row["episodes_without_collision"] < row["episodes"]


def test_bench_throughput_mode(tmp_path: Path):
    out = tmp_path / "tp"
    args = ["bench", "--mode", "throughput", "--sizes", "1,8", "--vehicle-steps", "2000"]
    assert main(args + ["--baseline-vehicle-steps", "40", "--out", str(out)]) == 0
    rows = json.loads((out / "throughput.json").read_text())
    assert [r["num_envs"] for r in rows] == [1, 8]
    for r in rows:
        assert r["env_steps_per_s"] > 0 and r["numpy_sync_steps_per_s"] > 0
        assert r["speedup_vs_numpy"] == pytest.approx(
            r["env_steps_per_s"] / r["numpy_sync_steps_per_s"]
        )


def test_bench_shield_mode(tmp_path: Path, capsys):
    out = tmp_path / "shield"
    args = ["bench", "shield", "--num-envs", "64", "--steps", "5", "--qp-cases", "300"]
    args += ["--long-steps", "2000", "--long-envs", "4", "--runs", "1", "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "bench_shield.json").read_text())
    assert result["qp"]["cases"] == 300 and result["qp"]["dense_ns_per_vehicle_step"] > 0
    assert result["qp"]["clarabel_over_dense"] > 1
    rows = {(r["shield"], r["policy"]): r for r in result["throughput"]}
    assert set(rows) == {
        (s, p) for s in ("default", "spheres_ground_tilt") for p in ("random", "hover")
    }
    for r in rows.values():
        assert len(r["ratios"]) == 1 and r["median_ratio"] == r["ratios"][0] > 0
    shielded = result["long_run"]["shielded"]
    assert shielded["vehicle_steps"] >= 2000
    # A random policy in obstacle fields: the shield keeps it off the ground and out of the
    # spheres, and without it the same policy crashes.
    assert shielded["collisions"] == 0 and shielded["ground_contacts"] == 0
    unshielded = result["long_run"]["unshielded"]
    assert unshielded["collisions"] + unshielded["ground_contacts"] > 0
    assert "median ratio" in capsys.readouterr().out


def test_train_then_bench_the_saved_model(tmp_path: Path):
    out = tmp_path / "ppo"
    args = ["train", "--out", str(out), "--timesteps", "600", "--num-envs", "4", "--shield", "on"]
    assert main(args + ["--no-progress"]) == 0
    assert (out / "model.zip").is_file() and (out / "normalization.npz").is_file()
    assert any((out / "tb").rglob("events.out.tfevents*"))
    safety = json.loads((out / "training_safety.json").read_text())
    for key in ("vehicle_steps", "unsafe_steps", "collision_steps", "shield_interventions"):
        assert key in safety
    assert safety["shield"] is True and safety["vehicle_steps"] >= 600
    # The trained agent flies its own env (ctbr, preview) in the benchmark's scenarios.
    rows = bench.run_matrix([f"sb3:{out}"], [True], ["paper"], [0], 2, 10, show_progress=False)
    assert rows[0]["vehicle_steps"] == 20
    rows = bench.run_matrix(
        [f"sb3:{out}"], [False], ["obstacle_field"], [0], 2, 10, show_progress=False
    )
    assert rows[0]["vehicle_steps"] == 20


def test_train_takes_env_settings_and_names_a_bad_one(tmp_path: Path):
    out = tmp_path / "motors"
    args = ["train", "--out", str(out), "--timesteps", "256", "--num-envs", "2"]
    settings = ["--set", "action_mode=motors", "--set", "obs_preview=0", "--no-progress"]
    assert main(args + settings) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["env_settings"]["action_mode"] == "motors" and meta["shield"] is True
    assert meta["env_settings"]["obs_preview"] == 0
    assert meta["env_settings"]["max_tracking_error"] == 1.2  # the training defaults stay
    assert meta["env_settings"]["distance_weight"] == 0.1
    assert set(meta["versions"]) >= {"torch", "stable-baselines3", "numpy", "gymnasium"}
    with pytest.raises(ValueError, match="disturbance"):
        main(args + ["--disturbance", '{"wind_sped": 1.0}', "--no-progress"])
    with pytest.raises(quadshield.UnknownSettingError, match="action_mod"):
        main(args + ["--set", "action_mod=ctbr", "--no-progress"])


def test_console_script_is_installed():
    exe = Path(sys.executable).with_name("quadshield")
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True)
    for command in ("paper", "bench", "train"):
        assert command in res.stdout


@pytest.mark.parametrize("env_id", [quadshield.CIRCLE_TRACK, quadshield.OBSTACLE_FIELD])
def test_rgb_array_render(env_id: str):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    blank = env.render()
    for _ in range(20):
        env.step(env.action_space.sample())
    img = env.render()
    assert img.shape == (320, 640, 3) and img.dtype == np.uint8
    assert not np.array_equal(img, blank)  # the vehicle moved and left a trail
    venv = gym.make_vec(env_id, num_envs=3, render_mode="rgb_array")
    venv.reset(seed=0)
    assert venv.render().shape == (320, 640, 3)


def test_train_sac_writes_a_loadable_model(tmp_path: Path):
    out = tmp_path / "sac"
    args = ["train", "--algo", "sac", "--out", str(out), "--timesteps", "1100", "--num-envs", "2"]
    assert main(args + ["--buffer-action", "applied", "--no-progress"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["algo"] == "sac" and meta["buffer_action"] == "applied"
    rows = bench.run_matrix([f"sb3:{out}"], [False], ["paper"], [0], 2, 5, show_progress=False)
    assert rows[0]["policy"] == f"sb3:{out}"


def test_bench_mpc_mode(tmp_path: Path):
    out = tmp_path / "mpc"
    args = ["bench", "mpc", "--horizons", "5", "--steps", "8", "--num-envs", "2", "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "bench_mpc.json").read_text())
    assert set(result["single_thread"]) == {"5"}
    timing = result["single_thread"]["5"]["median_ms"]
    assert timing["engine"] > 0 and timing["osqp"] > 0


def _run_without(module: str, code: str) -> subprocess.CompletedProcess:
    """Runs `code` in a fresh interpreter where `module` cannot be imported."""
    prelude = f"import sys; sys.modules[{module!r}] = None\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + code], capture_output=True, text=True, timeout=120
    )


def test_commands_name_the_missing_extra_before_doing_any_work(tmp_path: Path):
    out = tmp_path / "paper"
    res = _run_without(
        "matplotlib",
        f"from quadshield.cli import main; sys.exit(main(['paper', '--out', {str(out)!r}]))",
    )
    assert res.returncode == 2, res.stderr
    assert "pip install 'quadshield[plots]'" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()  # nothing flown, nothing written
    res = _run_without(
        "stable_baselines3",
        "from quadshield.cli import main; "
        f"sys.exit(main(['train', '--out', {str(tmp_path / 'ppo')!r}]))",
    )
    assert res.returncode == 2 and "quadshield[sb3]" in res.stderr
    res = _run_without("stable_baselines3", "import quadshield.sb3")
    assert res.returncode != 0 and "pip install 'quadshield[sb3]'" in res.stderr
    res = _run_without("osqp", "from quadshield.cli import main; sys.exit(main(['bench', 'mpc']))")
    assert res.returncode == 2 and "quadshield[bench]" in res.stderr
    # Without the extras the package itself still imports and flies.
    res = _run_without(
        "stable_baselines3",
        "import gymnasium, quadshield; e = gymnasium.make(quadshield.CIRCLE_TRACK); "
        "e.reset(seed=0); e.step(e.action_space.sample())",
    )
    assert res.returncode == 0, res.stderr

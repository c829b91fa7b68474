"""The training machinery: meta.json, load_policy/make_env, the buffer's actions, the evaluation,
and a short run that learns."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import load_example

import quadshield

pytest.importorskip("stable_baselines3")

from quadshield import train  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tiny")
    train.train(out, timesteps=1024, num_envs=4, eval_vehicles=2, seed=3, tracking_scale=0.8)
    return out


def test_behind_the_shield_under_a_disturbance_the_training_env_has_no_sphere_unless_told():
    nominal = train.train_settings({"tracking_scale": 0.8})
    assert nominal == {**train.TRAIN_SETTINGS, "tracking_scale": 0.8}
    assert train.train_settings({"disturbance": "none"}) == {
        **train.TRAIN_SETTINGS,
        "disturbance": "none",
    }
    for disturbance in ("realistic", {"wind_speed": 1.0}):
        kw = train.train_settings({"disturbance": disturbance})
        # Nor the start offset, measured on the nominal plant only.
        assert kw == {
            **train.TRAIN_SETTINGS,
            "start_noise": 0.0,
            "obstacles": [],
            "disturbance": disturbance,
        }
    sphere = [((0.0, 1.0, 2.0), 0.5)]
    kw = train.train_settings({"disturbance": "realistic", "obstacles": sphere})
    assert kw["obstacles"] == sphere
    assert train.train_settings({"disturbance": "realistic"}, defaults=False) == {
        "disturbance": "realistic"
    }
    # Without the shield there is no robust margin to grow the sphere: it stays.
    unshielded = train.train_settings({"disturbance": "realistic"}, shield=False)
    assert unshielded == {**train.TRAIN_SETTINGS, "start_noise": 0.0, "disturbance": "realistic"}
    assert nominal["start_noise"] == 0.3


def test_the_paper_evaluation_has_the_sphere_whatever_the_agent_trained_among():
    from quadshield.evaluation import EVAL_SCENARIOS

    assert EVAL_SCENARIOS["paper"]["obstacles"] == [{"center": [0.0, 1.0, 2.0], "radius": 0.5}]
    assert EVAL_SCENARIOS["circle"]["obstacles"] == []


def test_meta_records_the_env_and_every_setting(tiny: Path):
    meta = json.loads((tiny / "meta.json").read_text())
    assert meta["env_id"] == quadshield.CIRCLE_TRACK and meta["shield"] is True
    assert meta["env_kwargs"] == {**train.TRAIN_SETTINGS, "tracking_scale": 0.8}
    settings = meta["env_settings"]
    assert set(quadshield.settings.SETTING_KEYS) <= set(settings)
    assert settings["action_mode"] == "ctbr" and settings["tracking_scale"] == 0.8
    assert meta["algo"] == "ppo" and meta["timesteps"] == 1024 and meta["seed"] == 3
    for name in ("model.zip", "normalization.npz", "training_safety.json", "evaluation.json"):
        assert (tiny / name).is_file(), name
    safety = json.loads((tiny / "training_safety.json").read_text())
    assert safety["vehicle_steps"] >= 1024 and safety["unsafe_steps"] == 0
    report = json.loads((tiny / "evaluation.json").read_text())
    assert set(report["evaluation"]) == {"circle", "paper"}


def test_load_policy_round_trip(tiny: Path):
    policy = quadshield.load_policy(tiny)
    env = policy.make_env(num_envs=3)
    assert env.unwrapped.core.settings == policy.meta["env_settings"]
    obs, _ = env.reset(seed=0)
    actions, _ = policy.predict(obs)
    assert actions.shape == (3, 4) and np.all(np.abs(actions) <= 1)
    single, _ = policy.predict(obs[0])
    np.testing.assert_allclose(single, actions[0], atol=1e-6)
    # It normalises its observations itself, with the statistics it was trained with.
    stats = np.load(tiny / "normalization.npz")
    want = np.clip((obs - stats["mean"]) / np.sqrt(stats["var"] + stats["epsilon"]), -10, 10)
    np.testing.assert_allclose(policy.normalize(obs), want, rtol=1e-5, atol=1e-5)
    raw, _ = policy.model.predict(want.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(actions, raw, atol=1e-6)
    # Overrides: everything else stays as trained.
    other = policy.make_env(num_envs=2, shield=False, obstacles=[])
    s = other.unwrapped.core.settings
    assert s["obstacles"] == [] and s["action_mode"] == "ctbr" and s["obs_preview"] == 3
    obs, _ = other.reset(seed=0)
    _, _, _, _, info = other.step(policy.predict(obs)[0])
    assert "shield_status" not in info


def test_sac_buffer_stores_the_applied_action(tmp_path: Path):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from quadshield.sb3 import SB3VecEnv

    venv = VecNormalize(SB3VecEnv(quadshield.CIRCLE_TRACK, num_envs=2, shield=True))
    venv.seed(0)
    cls = train._sac_with_applied_actions()
    model = cls("MlpPolicy", venv, learning_starts=50, buffer_size=1000, seed=0, device="cpu")

    class Record(BaseCallback):
        def __init__(self):
            super().__init__()
            self.applied = []

        def _on_step(self):
            self.applied.append(venv.venv.last_columns["applied_action"].copy())
            return True

    rec = Record()
    model.learn(120, callback=rec)
    stored = model.replay_buffer.actions[: len(rec.applied)]
    np.testing.assert_allclose(stored, np.array(rec.applied), atol=1e-6)
    # The shield corrected the random exploration on the ground: what was stored is not the
    # actor's own action on every step.
    assert np.any(np.abs(stored) < 1.0)


def test_buffer_action_applied_needs_sac(tmp_path: Path):
    with pytest.raises(ValueError, match="buffer_action"):
        train.train(tmp_path, algo="ppo", buffer_action="applied", timesteps=10)
    with pytest.raises(ValueError, match="algo"):
        train.train(tmp_path, algo="dqn", timesteps=10)


def test_evaluate_counts_what_the_mpc_does():
    ev = train.evaluate("mpc", num_envs=2, steps=400)
    paper = ev["paper"]
    # The MPC behind the shield: no contact, and 400 steps are 0.4 turns (its detour around the
    # sphere, at a quarter turn, is in the 10-20 s window).
    assert paper["collisions"] == 0 and paper["ground_contacts"] == 0
    assert paper["episodes_ended_early"] == 0 and 0.3 < paper["mean_turns"] < 0.5
    assert paper["tracking_rmse_after_10s"] < 1.0 and paper["corrected_share"] > 0
    assert ev["circle"]["corrected_share"] < 0.05  # only during the climb from the ground
    assert ev["circle"]["tracking_rmse_after_10s"] < 0.01
    targets = train.meets_targets(ev)
    assert targets["paper"] is False  # 0.4 turns is not the revolution


def test_a_short_run_learns(tmp_path: Path):
    """A hovering start next to the reference, shield on: a short PPO run flies closer to the
    reference than the untrained agent it started from (same seed, same evaluation)."""
    # The env's reward scale, a constant learning rate and the off-track end at 3 m without a
    # slope, which learn sooner than the defaults on so short a budget (the defaults' learning is
    # guarded in test_learning.py); judged by the return (the untrained agent's episodes end off
    # track).
    settings = {
        "start_position": [1.0, 0.0, 2.0],
        "obstacles": [],
        "tracking_scale": 0.5,
        "distance_weight": 0.0,
        "tracking_warmup": 0.0,
        "max_tracking_error": 3.0,
    }
    kw = {"num_envs": 8, "eval_vehicles": 2, "hyperparameters": {"learning_rate": 3e-4}}
    untrained = train.train(tmp_path / "a", timesteps=512, **kw, **settings)
    trained = train.train(tmp_path / "b", timesteps=150_000, **kw, **settings)

    def score(summary):
        return summary["evaluation"]["circle"]["mean_return"]

    assert score(trained) > 2 * score(untrained)  # 116 against 26 here; at most 1000
    assert trained["training_safety"]["unsafe_steps"] == 0


def test_learning_rate_schedules_in_rl_zoo_notation():
    hp = train._schedules({"learning_rate": "lin_0.001", "clip_range": 0.2, "n_steps": 8})
    assert hp["learning_rate"](1.0) == pytest.approx(0.001)
    assert hp["learning_rate"](0.25) == pytest.approx(0.00025)
    assert hp["clip_range"] == 0.2 and hp["n_steps"] == 8
    hp = train._schedules({"learning_rate": "lin_0.0003_0.0002"})
    assert hp["learning_rate"](1.0) == pytest.approx(3e-4)
    assert hp["learning_rate"](0.0) == pytest.approx(2e-4)
    with pytest.raises(ValueError, match="learning_rate"):
        train._schedules({"learning_rate": "lin_a"})
    with pytest.raises(ValueError, match="learning_rate"):
        train._schedules({"learning_rate": "cosine_0.001"})


def test_the_learning_curve_script_runs_and_resumes(tmp_path: Path):
    """examples/train_compare.py end to end on a tiny budget: runs, curves, table; a second call
    reads the finished runs instead of training them again."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    args = [sys.executable, str(root / "examples" / "train_compare.py"), "--out", str(tmp_path)]
    # One PPO rollout is 32 vehicles × 128 steps = 4096 steps: two curve points.
    args += ["--timesteps", "512", "--seeds", "0", "--eval-every", "2048"]
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((tmp_path / "compare.json").read_text())
    assert {"ppo_shield_on_seed0", "ppo_shield_off_seed0", "mpc"} <= set(summary)
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert "| `mpc` |" in (tmp_path / "compare.md").read_text()
    curve = json.loads((tmp_path / "runs" / "ppo_shield_on_seed0" / "curve.json").read_text())
    assert [p["timesteps"] for p in curve] == [2048, 4096]
    stamp = (tmp_path / "runs" / "ppo_shield_on_seed0" / "model.zip").stat().st_mtime
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "runs" / "ppo_shield_on_seed0" / "model.zip").stat().st_mtime == stamp


def test_backends_are_named_and_a_missing_one_names_its_extra():
    import importlib.util

    from quadshield._extras import MissingDependency

    assert train.algorithms("sb3")["ppo"].__module__.startswith("stable_baselines3")
    with pytest.raises(ValueError, match="backend"):
        train.algorithms("tf")
    if importlib.util.find_spec("sbx") is None:
        with pytest.raises(MissingDependency, match=r"quadshield\[sbx\]"):
            train.algorithms("sbx")


def test_bad_budgets_and_unknown_cli_settings_are_named(tmp_path: Path):
    from quadshield.cli import main

    with pytest.raises(ValueError, match="timesteps"):
        train.train(tmp_path, timesteps=0)
    with pytest.raises(ValueError, match="eval_every"):
        train.train(tmp_path, timesteps=10, eval_every=-1)
    with pytest.raises(ValueError, match="num_envs"):
        main(["train", "--out", str(tmp_path), "--num-envs", "0", "--timesteps", "64"])
    with pytest.raises(quadshield.UnknownSettingError, match="seed"):
        main(["train", "--out", str(tmp_path), "--set", "seed=3"])


def test_evaluation_goes_on_when_vehicles_end_at_different_steps():
    """Hovering in place from noisy mid-air starts, each vehicle goes off track (0.5 m) when the
    reference has moved far enough from it, each at its own step: the ended vehicles are
    restarted and left out, the rest fly on (DISABLED autoreset would refuse otherwise)."""
    meta = {
        "env_id": quadshield.CIRCLE_TRACK,
        "env_kwargs": {"action_mode": "ctbr", "max_tracking_error": 0.5, "obstacles": []},
        "shield": True,
    }
    policy = train.TrainedPolicy(_Zero(), meta, None)
    scenario = {"start_position": [1.0, 0.0, 2.0], "start_noise": 0.15}
    ev = train.evaluate(policy, num_envs=6, steps=120, scenarios={"noisy": scenario})["noisy"]
    assert ev["episodes_ended_early"] == 6 and ev["collisions"] == 0


def _untimed(path: Path):
    """A JSON file without its wall times (keys ending in `seconds`), which differ by nature."""

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if not k.endswith("seconds")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    return strip(json.loads(path.read_text()))


class _Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 4), np.float32), None


# Checkpoints and resuming: 4 vehicles, 32-step rollouts (128 env steps each), 1024 steps.
_RUN = {
    "timesteps": 1024,
    "num_envs": 4,
    "eval_vehicles": 2,
    "seed": 5,
    "eval_every": 512,
    "hyperparameters": {"n_steps": 32},
}


def _interrupt_at(monkeypatch, steps: int, signum: int = 2) -> None:
    """Delivers `signum` to this process from inside learning once `steps` env steps are done."""
    import os

    class Interrupting(train.SafetyCounter):
        def _on_step(self) -> bool:
            if self.num_timesteps == steps:
                os.kill(os.getpid(), signum)
            return super()._on_step()

    monkeypatch.setattr(train, "SafetyCounter", Interrupting)


def _params(folder: Path) -> dict[str, np.ndarray]:
    model = train.load_policy(folder).model
    return {k: v.numpy() for k, v in model.policy.state_dict().items()}


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    """An uninterrupted run, checkpointed every 256 steps."""
    out = tmp_path_factory.mktemp("straight")
    train.train(out, checkpoint_every=256, **_RUN)
    return out


def test_a_run_checkpoints_and_its_last_checkpoint_is_the_end(straight: Path):
    ck = straight / train.CHECKPOINT
    for name in ("model.zip", "env.pkl", "state.pkl", "normalization.npz", "meta.json"):
        assert (ck / name).is_file(), name
    meta = json.loads((ck / "meta.json").read_text())
    assert meta["timesteps_done"] == 1024 and meta["checkpoint_every"] == 256
    assert meta["train_args"]["hyperparameters"] == {"n_steps": 32}
    # No temporary folder left behind; the final statistics are the run's.
    assert sorted(p.name for p in straight.iterdir() if p.name.startswith(".")) == []
    for key in ("mean", "var"):
        np.testing.assert_array_equal(
            np.load(ck / "normalization.npz")[key], np.load(straight / "normalization.npz")[key]
        )
    # The default interval: a tenth of the budget.
    assert train.default_checkpoint_every(6_000_000) == 600_000


def test_sigint_checkpoints_and_the_resumed_run_equals_the_uninterrupted_one(
    straight: Path, tmp_path: Path, monkeypatch
):
    """SIGINT mid-rollout: a checkpoint at the next rollout boundary (384 steps), then
    TrainingInterrupted (exit code 130) with the previous handler back; resumed, the run ends
    with the same budget and bit for bit the same parameters, safety counts, curve and
    evaluation as the uninterrupted run of the same seed."""
    import signal

    before = signal.getsignal(signal.SIGINT)
    _interrupt_at(monkeypatch, 300)
    with pytest.raises(train.TrainingInterrupted, match="SIGINT at 384 of 1024") as e:
        train.train(tmp_path, **_RUN)
    assert e.value.exit_code == 130 and signal.getsignal(signal.SIGINT) is before
    assert not (tmp_path / "model.zip").exists()  # not finished: only the checkpoint
    assert train.checkpoint_meta(tmp_path)["timesteps_done"] == 384
    monkeypatch.undo()
    with pytest.raises(ValueError, match="`algo` conflicts with the run being resumed"):
        train.resume(tmp_path, algo="sac")
    with pytest.raises(ValueError, match="no checkpoint to resume"):
        train.resume(tmp_path / "nothing")
    summary = train.resume(tmp_path, seed=5, env_id="paper")  # agreeing arguments pass
    assert summary["timesteps_flown"] == 1024 and summary["resumes"] == 1
    a, b = _params(straight), _params(tmp_path)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for name in ("training_safety.json", "evaluation.json"):
        assert _untimed(tmp_path / name) == _untimed(straight / name), name

    def curve(folder):
        return [
            {k: v for k, v in p.items() if k != "wall_s"} for p in _untimed(folder / "curve.json")
        ]

    assert curve(tmp_path) == curve(straight) and len(curve(straight)) == 2
    for key in ("mean", "var"):
        np.testing.assert_array_equal(
            np.load(tmp_path / "normalization.npz")[key],
            np.load(straight / "normalization.npz")[key],
        )


def test_a_crashed_run_resumes_from_its_last_periodic_checkpoint(
    straight: Path, tmp_path: Path, monkeypatch
):
    """No signal: the process dies (here an exception at step 450) after the periodic
    checkpoint at 256 steps, with a half-written checkpoint and the crash between the two renames
    (only `.checkpoint.old/` left); resumed from it, the run equals the uninterrupted one."""

    class Crash(train.SafetyCounter):
        def _on_step(self) -> bool:
            if self.num_timesteps == 448:
                raise RuntimeError("crash")
            return super()._on_step()

    monkeypatch.setattr(train, "SafetyCounter", Crash)
    with pytest.raises(RuntimeError, match="crash"):
        train.train(tmp_path, checkpoint_every=256, **_RUN)
    monkeypatch.undo()
    (tmp_path / train.CHECKPOINT).rename(tmp_path / ".checkpoint.old")
    (tmp_path / ".checkpoint.tmp-1").mkdir()
    assert train.checkpoint_meta(tmp_path)["timesteps_done"] == 256
    train.resume(tmp_path)
    a, b = _params(straight), _params(tmp_path)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert (tmp_path / "training_safety.json").read_text() == (
        straight / "training_safety.json"
    ).read_text()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_sac_resumes_bit_for_bit_with_its_replay_buffer(tmp_path: Path, monkeypatch):
    """SAC (warm-up actions drawn from the action space, then updates every step): interrupted
    past its warm-up by SIGTERM (exit code 143), resumed, equal to the uninterrupted run."""
    import signal

    run = {**_RUN, "algo": "sac", "timesteps": 240, "eval_every": 0}
    run["hyperparameters"] = {"learning_starts": 80, "buffer_size": 1000}
    train.train(tmp_path / "a", **run)
    _interrupt_at(monkeypatch, 120, signal.SIGTERM)
    with pytest.raises(train.TrainingInterrupted, match="SIGTERM at 120 of 240") as e:
        train.train(tmp_path / "b", **run)
    assert e.value.exit_code == 143
    assert (tmp_path / "b" / train.CHECKPOINT / "replay_buffer.pkl").is_file()
    monkeypatch.undo()
    train.resume(tmp_path / "b")
    a, b = _params(tmp_path / "a"), _params(tmp_path / "b")
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for name in ("training_safety.json", "evaluation.json"):
        assert _untimed(tmp_path / "a" / name) == _untimed(tmp_path / "b" / name)


def test_cli_resume_continues_and_refuses_conflicts(tmp_path: Path, monkeypatch, capsys):
    """`quadshield train` interrupted by SIGINT exits with 130 naming the checkpoint;
    `--resume` refuses a folder without a checkpoint and conflicting options, and continues with
    the run's own settings to its budget."""
    from quadshield.cli import main

    out = tmp_path / "run"
    # Two rollouts of 4 × 128 steps; the signal in the first, the checkpoint at 512 steps.
    args = ["train", "--out", str(out), "--timesteps", "1024", "--num-envs", "4", "--seed", "2"]
    args += ["--set", "tracking_scale=0.8", "--no-progress"]
    _interrupt_at(monkeypatch, 300)
    assert main(args) == 130
    assert "SIGINT at 512 of 1024 steps" in capsys.readouterr().err
    monkeypatch.undo()
    with pytest.raises(SystemExit, match="no checkpoint to resume"):
        main(["train", "--resume", str(tmp_path / "empty")])
    with pytest.raises(SystemExit, match=r"--algo sac conflicts .*trained with ppo"):
        main(["train", "--resume", str(out), "--algo", "sac"])
    with pytest.raises(SystemExit, match=r"--set tracking_scale 0.5 conflicts"):
        main(["train", "--resume", str(out), "--set", "tracking_scale=0.5"])
    with pytest.raises(SystemExit, match="--out"):
        main(["train", "--resume", str(out), "--out", str(tmp_path / "elsewhere")])
    # Options that agree are accepted.
    assert main(["train", "--resume", str(out), "--seed", "2", "--no-progress"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["timesteps_flown"] == 1024 and meta["env_kwargs"]["tracking_scale"] == 0.8
    assert meta["resumes"] == 1
    safety = json.loads((out / "training_safety.json").read_text())
    assert safety["vehicle_steps"] == 1024


def test_sigterm_to_a_running_command_leaves_a_usable_checkpoint(tmp_path: Path):
    """A real `quadshield train` process sent SIGTERM once its first checkpoint exists exits
    with 143 after writing a checkpoint at a rollout boundary; the checkpoint is a usable
    policy (load_policy reads it as a run's folder) and its env stack loads and steps."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    argv = ["train", "--out", str(out), "--timesteps", "40960", "--num-envs", "4"]
    argv += ["--checkpoint-every", "512", "--no-progress"]
    code = f"import sys; from quadshield.cli import main; sys.exit(main({argv!r}))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while not (out / train.CHECKPOINT / "state.pkl").is_file():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 143, err[-2000:]
    assert "interrupted by SIGTERM" in err and "--resume" in err
    done = train.checkpoint_meta(out)["timesteps_done"]
    assert 512 <= done < 40960 and done % 512 == 0
    assert not (out / "model.zip").exists()
    policy = train.load_policy(out / train.CHECKPOINT)
    venv, state = train._read_env_state(out / train.CHECKPOINT)
    assert state["timesteps"] == done and venv.num_envs == 4
    actions, _ = policy.model.predict(venv.normalize_obs(venv.venv.venv.reset()))
    assert actions.shape == (4, 4)
    venv.step(actions)


def test_a_signal_in_the_last_rollout_stops_before_the_evaluation(tmp_path: Path, monkeypatch):
    """The budget is one rollout: learning ends with it, the final checkpoint is written and the
    run stops as asked; resuming learns nothing more and writes the outputs."""
    run = {**_RUN, "timesteps": 128, "eval_every": 0}
    _interrupt_at(monkeypatch, 64)
    with pytest.raises(train.TrainingInterrupted, match="SIGINT at 128 of 128"):
        train.train(tmp_path, **run)
    assert not (tmp_path / "evaluation.json").exists()
    monkeypatch.undo()
    summary = train.resume(tmp_path)
    assert summary["timesteps_flown"] == 128 and (tmp_path / "evaluation.json").is_file()


def test_an_agent_trained_in_an_airspace_is_evaluated_in_its_airspace(tmp_path):
    summary = train.train(
        tmp_path, env_id="quadshield/Swap-v0", timesteps=1024, num_envs=8, eval_vehicles=8
    )
    report = json.loads((tmp_path / "evaluation.json").read_text())
    ev = report["evaluation"]
    assert set(ev) == {"airspace"} and set(report["targets"]) == {"airspace"}
    # The swap's own episode (400 steps) and airspaces (one of 8), its contacts counted.
    assert ev["airspace"]["vehicles"] == 8 and ev["airspace"]["steps"] == 400
    assert ev["airspace"]["min_separation"] is not None
    assert summary["timesteps"] == 1024


def test_in_a_shared_airspace_the_defaults_observe_the_neighbours_and_leave_room():
    for env_id in ("quadshield/Swap-v0", "swap", "quadshield/Airspace-v0", "airspace"):
        kw = train.train_settings({}, env_id=env_id)
        assert kw == {**train.TRAIN_SETTINGS, **train.AIRSPACE_TRAIN_SETTINGS}
        assert (
            train.train_settings({"max_tracking_error": 2.0}, env_id=env_id)["max_tracking_error"]
            == 2.0
        )
    assert train.train_settings({}) == train.TRAIN_SETTINGS
    assert train.train_settings({}, env_id="quadshield/Swap-v0", defaults=False) == {}


def test_the_tracking_split_example_parts_add_up_to_the_evaluations_rmse(tiny: Path):
    s = load_example("tracking_split").split(
        str(tiny), vehicles=2, steps=300, max_tracking_error=None
    )
    # Radial, along-track and vertical are orthogonal: their RMS add up in squares to the RMSE
    # the evaluation reports over the same counted steps after 10 s.
    rms = np.sqrt(sum(v**2 for v in s["rms_m"].values()))
    assert s["tracking_rmse_after_10s"] is not None
    assert rms == pytest.approx(s["tracking_rmse_after_10s"], rel=1e-9)
    assert len(s["times_s"]) == 100 and min(s["times_s"]) > 10.0

"""The MPC baseline (issue 3): its QP against an independent solver, closed-loop tracking, the
paper's Fig. 1 pass through the sphere, batch = single solves, and the SB3-style policy."""

from __future__ import annotations

import clarabel
import gymnasium
import numpy as np
import pytest
import scipy.sparse as sp
from stable_baselines3.common.evaluation import evaluate_policy

from quadshield import _core
from quadshield.mpc import MPCPolicy

NO_OBSTACLES = {"obstacles": [], "terminate_on_collision": False}


def random_state(rng: np.random.Generator, center, spread: float) -> np.ndarray:
    """A state near `center`: position within ±spread m, tilted up to ~0.3·spread rad, moving."""
    x = np.zeros(13)
    x[0:3] = np.asarray(center) + rng.uniform(-spread, spread, 3)
    q = np.concatenate([[1.0], rng.uniform(-0.15, 0.15, 3) * spread])
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = rng.uniform(-0.5, 0.5, 3) * spread
    x[10:13] = rng.uniform(-1.0, 1.0, 3) * spread
    return x


def solve_independently(qp: dict) -> tuple[np.ndarray, np.ndarray]:
    """The exported QP solved by the `clarabel` Python package, at tight tolerances."""
    P = sp.csc_matrix((qp["P_data"], qp["P_indices"], qp["P_indptr"]), shape=qp["P_shape"])
    A = sp.csc_matrix((qp["A_data"], qp["A_indices"], qp["A_indptr"]), shape=qp["A_shape"])
    cones = [clarabel.ZeroConeT(qp["zero_rows"]), clarabel.NonnegativeConeT(qp["nonneg_rows"])]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(P, qp["q"], A, qp["b"], cones, settings).solve()
    assert str(sol.status) == "Solved", sol.status
    return np.asarray(sol.x), np.asarray(sol.z)


@pytest.mark.parametrize("mode", ["preview", "paper"])
def test_qp_matches_an_independent_solver_and_satisfies_kkt(mode):
    rng = np.random.default_rng(1 if mode == "preview" else 2)
    mpc = _core.Mpc({"mode": mode, "horizon": 20})
    for trial in range(24):
        # A random reference circle and a random state near (or far from) it.
        reference = {
            "radius": rng.uniform(0.5, 2.0),
            "altitude": rng.uniform(1.0, 3.0),
            "period": rng.uniform(20.0, 60.0),
            "phase": rng.uniform(0.0, 6.3),
        }
        batch = _core.Batch(1, "paper", {**NO_OBSTACLES, "reference": reference}, "disabled")
        t = rng.uniform(0.0, 50.0)
        x = random_state(rng, batch.reference(t)[0], 0.05 if trial % 3 == 0 else 1.0)
        qp = mpc.export_qp(batch, 0, state=x, time=t)
        assert qp["status"] == 0
        z_ref, y_ref = solve_independently(qp)
        z, y, s = qp["z"], qp["y"], qp["s"]
        # Same solution as the independent solver, to 1e-6.
        np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-6)
        # The applied input is that solution's first input (whichever path computed it).
        p = batch.params(0)
        np.testing.assert_allclose(qp["input"], z_ref[:4] + qp["u_hover"], rtol=0, atol=1e-6)
        # Motor limits.
        u = z[:4] + qp["u_hover"]
        assert np.all(u >= p["motor_min"] - 1e-7) and np.all(u <= p["motor_max"] + 1e-7)
        assert np.all(qp["input"] >= p["motor_min"]) and np.all(qp["input"] <= p["motor_max"])
        # KKT: stationarity, primal feasibility, cone membership, complementarity.
        P = sp.csc_matrix((qp["P_data"], qp["P_indices"], qp["P_indptr"]), shape=qp["P_shape"])
        A = sp.csc_matrix((qp["A_data"], qp["A_indices"], qp["A_indptr"]), shape=qp["A_shape"])
        Pf = P + sp.triu(P, 1).T
        scale = 1.0 + np.abs(Pf @ z).max() + np.abs(qp["q"]).max()
        assert np.abs(Pf @ z + qp["q"] + A.T @ y).max() < 1e-6 * scale
        assert np.abs(A @ z + s - qp["b"]).max() < 1e-7 * (1.0 + np.abs(qp["b"]).max())
        nz = qp["zero_rows"]
        assert np.abs(s[:nz]).max() < 1e-9
        assert s[nz:].min() > -1e-9 and y[nz:].min() > -1e-9
        assert abs(s[nz:] @ y[nz:]) < 1e-6 * scale
        del y_ref


def fly(mode: str, steps: int = 1000, **settings) -> dict[str, np.ndarray]:
    """The paper scenario (one vehicle, from the paper's start) flown by the MPC."""
    batch = _core.Batch(1, "paper", {"terminate_on_collision": False, **settings}, "disabled")
    batch.reset(seeds=np.array([0], dtype=np.uint64))
    mpc = _core.Mpc({"mode": mode})
    err, dist, status = [], [], []
    for _ in range(steps):
        _, actions, st = mpc.compute(batch)
        _, _, terminated, _, info = batch.step(actions)
        assert not terminated[0]
        err.append(info["tracking_error"][0])
        dist.append(info["min_distance"][0])
        status.append(st[0])
    assert mpc.not_solved == 0 and not np.any(status)
    return {"error": np.array(err), "min_distance": np.array(dist)}


def test_preview_tracks_the_circle_and_point_tracking_lags():
    rmse = {}
    for mode in ("preview", "paper"):
        e = fly(mode, obstacles=[])["error"]
        rmse[mode] = float(np.sqrt(np.mean(e[200:] ** 2)))  # after the first 10 s
    print(f"position RMSE after 10 s: preview {rmse['preview']:.2e} m, paper {rmse['paper']:.3f} m")
    assert rmse["preview"] < 0.02
    assert rmse["paper"] > rmse["preview"]
    assert rmse["paper"] > 0.05  # the lag of point tracking is visible, not a rounding effect


@pytest.mark.parametrize("mode", ["preview", "paper"])
def test_unshielded_mpc_passes_through_the_sphere(mode):
    # The paper's Fig. 1: sphere of radius 0.5 at (0, 1, 2) on the circle, no shield.
    d = fly(mode)["min_distance"]
    to_centre = d.min() + 0.5
    print(f"{mode}: smallest distance to the sphere centre {to_centre:.3f} m")
    assert to_centre < 0.5


def test_the_detour_moves_only_the_targets_near_an_obstacle():
    # The paper's sphere (0.5 m at (0, 1, 2)) on the circle: at the start (1, 0, 2), 1.41 m from
    # its centre, a detour of 0.3 m leaves the horizon's targets (and so the inputs) as they are;
    # one of 1 m moves them (the start's target is inside 1.5 m), and so does any detour where
    # the circle runs through the sphere (12.5 s: its centre's point; the targets enter the QP's
    # equality rows). Its QP is still the one an independent Clarabel solves.
    batch = _core.Batch(1, "paper", {"terminate_on_collision": False}, "disabled")
    batch.reset(seeds=np.array([0], dtype=np.uint64))
    x = batch.states[0].copy()
    plain = _core.Mpc({})
    assert np.array_equal(_core.Mpc({"detour": 0.3}).compute(batch)[0], plain.compute(batch)[0])
    assert not np.array_equal(_core.Mpc({"detour": 1.0}).compute(batch)[0], plain.compute(batch)[0])
    x[0:3] = [0.0, 1.0 - 0.9, 2.0]
    batch.reset(seeds=np.array([0], dtype=np.uint64), states=x[None, :])
    qp_plain = plain.export_qp(batch, 0, time=12.5)
    qp_detour = _core.Mpc({"detour": 0.3}).export_qp(batch, 0, time=12.5)
    assert not np.array_equal(qp_plain["b"], qp_detour["b"])
    assert not np.array_equal(qp_plain["input"], qp_detour["input"])
    z_ref, _ = solve_independently(qp_detour)
    np.testing.assert_allclose(qp_detour["z"], z_ref, rtol=0, atol=1e-6)


def test_batch_equals_single_solves_bit_for_bit():
    n = 64
    rng = np.random.default_rng(5)
    # Privileged: the MPC solves each vehicle's own (true) parameters.
    errors = {"mass_error": 0.2, "inertia_error": 0.2}
    settings = {**NO_OBSTACLES, "disturbance": errors, "privileged": True}
    states = np.array([random_state(rng, (1.0, 0.0, 2.0), 0.5) for _ in range(n)])
    seeds = np.arange(100, 100 + n, dtype=np.uint64)
    batch = _core.Batch(n, "paper", settings, "disabled")
    batch.reset(seeds=seeds, states=states)
    assert len({batch.params(i)["mass"] for i in range(n)}) == n  # randomised per vehicle
    for mode in ("preview", "paper"):
        inputs, actions, status = _core.Mpc({"mode": mode}, num_threads=2).compute(batch)
        assert inputs.shape == (n, 4) and inputs.dtype == np.float64
        assert actions.shape == (n, 4) and actions.dtype == np.float32
        assert status.shape == (n,) and status.dtype == np.uint8 and not status.any()
        assert np.all(np.abs(actions) <= 1.0)
        one_thread = _core.Mpc({"mode": mode}, num_threads=1).compute(batch)
        assert np.array_equal(one_thread[0], inputs)
        single_mpc = _core.Mpc({"mode": mode})
        for i in range(n):
            single = _core.Batch(1, "paper", settings, "disabled")
            single.reset(seeds=seeds[i : i + 1], states=states[i : i + 1])
            assert single.params(0) == batch.params(i)
            u, a, st = single_mpc.compute(single)
            assert np.array_equal(u[0], inputs[i]) and np.array_equal(a[0], actions[i])
            assert st[0] == status[i]


def test_bad_settings_raise_value_error_naming_the_key():
    for key, value in [
        ("horizon", 0),
        ("q_diag", [1.0, 2.0]),
        ("q_diag", -1.0),
        ("q_scale", 0.0),
        ("r_diag", [1, 1, 1, 0]),
        ("terminal", "lqr"),
        ("max_iter", 0),
        ("tolerance", 1.0),
        ("mode", "fast"),
        ("detour", -0.5),
    ]:
        with pytest.raises(ValueError, match=f"`{key}"):
            _core.Mpc({key: value})
    # A value of the wrong type is a TypeError, as for the env settings.
    for key, value in [
        ("horizon", 2.5),
        ("q_scale", "big"),
        ("r_diag", "1 1 1 1"),
        ("terminal", [1.0]),
        ("mode", 3),
        ("unconstrained_first", "yes"),
        ("detour", "far"),
    ]:
        with pytest.raises(TypeError, match=f"`{key}"):
            _core.Mpc({key: value})
    with pytest.raises(ValueError, match="unknown MPC setting `horizn`"):
        _core.Mpc({"horizn": 10})
    env = _core.Batch(1, "paper", NO_OBSTACLES, "disabled")
    with pytest.raises(ValueError, match="`mode`"):
        MPCPolicy(env, mode="fast")
    with pytest.raises(ValueError, match="`horizon`"):
        MPCPolicy(env, horizon=-1)
    with pytest.raises(ValueError, match="state"):
        _core.Mpc().export_qp(env, 0, state=np.zeros(12))
    with pytest.raises(ValueError, match="index"):
        _core.Mpc().export_qp(env, 3)


def test_policy_predict_and_evaluate_policy():
    import quadshield

    env = gymnasium.make(quadshield.CIRCLE_TRACK, max_steps=200, **NO_OBSTACLES)
    policy = MPCPolicy(env)
    assert "true state" in MPCPolicy.__doc__
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs)
    assert action.shape == (4,) and action.dtype == np.float32 and state is None
    assert policy.last_status.shape == (1,)
    mean, _ = evaluate_policy(policy, env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean > 0
    assert policy.infeasible_count == 0 and policy.solves >= 400
    env.close()

    venv = gymnasium.make_vec(quadshield.CIRCLE_TRACK, num_envs=3, max_steps=50, **NO_OBSTACLES)
    obs, _ = venv.reset(seed=1)
    actions, _ = MPCPolicy(venv, mode="paper").predict(obs)
    assert actions.shape == (3, 4)
    with pytest.raises(ValueError, match="vehicles"):
        MPCPolicy(venv).predict(obs[:2])
    venv.close()


def test_policy_on_the_sb3_vec_env():
    import quadshield
    from quadshield.sb3 import SB3VecEnv

    venv = SB3VecEnv(quadshield.CIRCLE_TRACK, 2, max_steps=100, **NO_OBSTACLES)
    policy = MPCPolicy(venv)
    mean, _ = evaluate_policy(policy, venv, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean > 0
    assert policy.infeasible_count == 0
    venv.close()

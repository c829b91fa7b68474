"""`quadshield.sb3.SB3VecEnv`: the batch as a stable-baselines3 VecEnv."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CIRCLE, FIELD, HOVER_ACTION, hover_actions
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from quadshield.sb3 import SB3VecEnv

AIR = {"start_position": (1.0, 0.0, 2.0)}


@pytest.fixture
def make_sb3():
    made = []

    def _make(env_id=FIELD, num_envs=4, **kwargs):
        env = SB3VecEnv(env_id, num_envs, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def test_is_a_vec_env(make_sb3):
    env = make_sb3(CIRCLE, 3)
    assert isinstance(env, VecEnv)
    assert env.num_envs == 3
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (4,)
    obs = env.reset()
    assert obs.shape == (3,) + env.observation_space.shape and obs.dtype == np.float32
    obs, rew, done, infos = env.step(hover_actions(3))
    assert obs.shape == (3,) + env.observation_space.shape
    assert rew.shape == (3,) and done.shape == (3,) and done.dtype == np.bool_
    assert isinstance(infos, list) and len(infos) == 3
    assert all("cost" in info for info in infos)


def test_ppo_learns_with_vec_monitor_and_vec_normalize(make_sb3):
    env = make_sb3(FIELD, 8, max_steps=64, start_noise=0.1, **AIR)
    venv = VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=True)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=128,
        batch_size=256,
        n_epochs=2,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=4096)
    assert model.num_timesteps >= 4096
    # VecMonitor saw finished episodes.
    assert len(model.ep_info_buffer) > 0
    assert all(np.isfinite(e["r"]) and e["l"] >= 1 for e in model.ep_info_buffer)
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8, 4)
    assert np.isfinite(venv.obs_rms.mean).all()
    venv.close()


def test_terminal_observation_and_time_limit_truncated(make_sb3):
    env = make_sb3(CIRCLE, 3, max_steps=4, **AIR)
    env.reset()
    for k in range(1, 5):
        obs, rew, done, infos = env.step(hover_actions(3))
        if k < 4:
            assert not done.any()
            assert all("terminal_observation" not in i for i in infos)
    assert done.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        term = info["terminal_observation"]
        assert isinstance(term, np.ndarray) and term.shape == env.observation_space.shape
        assert not np.array_equal(term, obs[i])  # obs is already the next episode's first
    # The returned obs is the reset observation.
    fresh = make_sb3(CIRCLE, 3, max_steps=4, **AIR)
    np.testing.assert_array_equal(obs, fresh.reset())


def test_termination_is_not_time_limit(make_sb3):
    env = make_sb3(CIRCLE, 2, obstacles=[((1.0, 0.0, 2.0), 0.3)], **AIR)
    env.reset()
    _, rew, done, infos = env.step(hover_actions(2))
    assert done.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False
        assert info["collision"] is True
        assert "terminal_observation" in info


def test_seed_reproduces(make_sb3):
    def run(seed):
        env = make_sb3(FIELD, 4, start_noise=0.3, max_steps=20, **AIR)
        env.seed(seed)
        out = [env.reset()]
        rng = np.random.default_rng(0)
        for _ in range(50):
            a = np.clip(HOVER_ACTION + 0.3 * rng.normal(size=(4, 4)), -1, 1).astype(np.float32)
            obs, rew, done, infos = env.step(a)
            out += [obs, rew, done]
            out += [i["terminal_observation"] for i in infos if "terminal_observation" in i]
        return out

    a, b, c = run(3), run(3), run(4)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_seed_rule_matches_gymnasium_vector_env(make_sb3):
    import gymnasium

    env = make_sb3(FIELD, 3, start_noise=0.3)
    env.seed(10)
    obs = env.reset()
    venv = gymnasium.make_vec(FIELD, num_envs=3, start_noise=0.3)
    obs_v, _ = venv.reset(seed=10)
    np.testing.assert_array_equal(obs, obs_v)
    np.testing.assert_array_equal(env.states, venv.states)
    venv.close()


def test_options_at_reset_set_the_state(make_sb3):
    env = make_sb3(CIRCLE, 2)
    x = np.zeros(13)
    x[0:3] = (0.2, 0.3, 1.5)
    x[3] = 1.0
    env.set_options({"state": x})
    env.reset()
    np.testing.assert_array_equal(env.states, np.stack([x, x]))
    # Options apply once.
    env.reset()
    assert env.states[0, 2] == 0.0


def test_reset_infos(make_sb3):
    env = make_sb3(CIRCLE, 5)
    env.reset()
    assert isinstance(env.reset_infos, list) and len(env.reset_infos) == 5
    assert all(isinstance(i, dict) for i in env.reset_infos)


def test_get_attr_set_attr_env_method_env_is_wrapped(make_sb3):
    env = make_sb3(CIRCLE, 4)
    env.reset()
    vals = env.get_attr("render_mode")
    assert vals == [None] * 4
    assert len(env.get_attr("num_envs", indices=[1, 3])) == 2
    assert len(env.get_attr("num_envs", indices=2)) == 1
    wrapped = env.env_is_wrapped(Monitor)
    assert isinstance(wrapped, list) and wrapped == [False] * 4
    assert env.env_is_wrapped(Monitor, indices=[0, 1]) == [False, False]
    env.set_attr("some_attribute", 3)
    assert env.get_attr("some_attribute") == [3] * 4


class HoverPolicy:
    """The smallest object evaluate_policy accepts: SB3's predict signature, hover actions."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        n = observation.shape[0]
        return hover_actions(n), state


def test_evaluate_policy_with_a_predict_object(make_sb3):
    env = make_sb3(CIRCLE, 2, max_steps=20, **AIR)
    rewards, lengths = evaluate_policy(
        HoverPolicy(), env, n_eval_episodes=4, return_episode_rewards=True, warn=False
    )
    assert len(rewards) == 4 and lengths == [20, 20, 20, 20]
    assert all(np.isfinite(r) for r in rewards)
    mean, std = evaluate_policy(HoverPolicy(), env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and np.isfinite(std)


def test_evaluate_policy_through_vec_monitor(make_sb3):
    env = VecMonitor(make_sb3(CIRCLE, 2, max_steps=10, **AIR))
    rewards, lengths = evaluate_policy(
        HoverPolicy(), env, n_eval_episodes=2, return_episode_rewards=True
    )
    assert lengths == [10, 10]


def test_unknown_env_id_is_a_value_error():
    with pytest.raises(ValueError, match="scenario"):
        SB3VecEnv("quadshield/Nope-v0", 2)


def test_bad_actions_rejected_and_env_usable(make_sb3):
    env = make_sb3(CIRCLE, 2, **AIR)
    env.reset()
    before = env.states
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros((3, 4), dtype=np.float32))
    with pytest.raises(ValueError, match="action"):
        env.step(np.full((2, 4), np.nan, dtype=np.float32))
    np.testing.assert_array_equal(env.states, before)
    env.step(hover_actions(2))


def test_sb3_vec_env_takes_a_quadshield_env_or_says_what_it_takes():
    import gymnasium

    made = gymnasium.make_vec(CIRCLE, num_envs=8, max_steps=5, shield=True)
    venv = SB3VecEnv(made)
    assert venv.num_envs == 8 and venv.scenario == "paper"
    venv.seed(0)
    venv.reset()
    for _ in range(5):
        _, _, dones, infos = venv.step(np.zeros((8, 4), np.float32))
    # The settings came along: episodes end after max_steps = 5, SB3's way.
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all("terminal_observation" in i for i in infos)
    # Keywords override the env's settings; a single env gives one vehicle.
    assert SB3VecEnv(made, max_steps=7).core.max_steps == 7
    one = SB3VecEnv(gymnasium.make(FIELD))
    assert one.num_envs == 1 and one.scenario == "obstacle_field"
    with pytest.raises(TypeError, match="quadshield env id"):
        SB3VecEnv(42)


def test_sb3_vec_env_keeps_its_env_id_keyword():
    venv = SB3VecEnv(env_id=FIELD, num_envs=2)
    assert venv.env_id == FIELD and venv.num_envs == 2

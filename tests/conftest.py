"""Shared fixtures and helpers of the Python test suite."""

from __future__ import annotations

import importlib.util
import os
import sys
import warnings
from pathlib import Path
from types import ModuleType

import gymnasium
import numpy as np
import pytest

# `reference_model` lives beside the tests; make it importable however pytest is invoked.
sys.path.insert(0, os.path.dirname(__file__))

import quadshield  # noqa: E402  (registers the ids)

CIRCLE = quadshield.CIRCLE_TRACK
FIELD = quadshield.OBSTACLE_FIELD
ENV_IDS = (CIRCLE, FIELD)

#: The paper's vehicle: the normalised action of the hover input mg/4 with limits 0.2mg..0.6mg.
HOVER_ACTION = -0.75


def hover_actions(n: int | None = None) -> np.ndarray:
    if n is None:
        return np.full(4, HOVER_ACTION, dtype=np.float32)
    return np.full((n, 4), HOVER_ACTION, dtype=np.float32)


def rest_state(pos=(1.0, 0.0, 2.0), vel_body=(0.0, 0.0, 0.0), rate_body=(0.0, 0.0, 0.0)):
    """A level state at `pos` with the given body velocity and rates."""
    x = np.zeros(13)
    x[0:3] = pos
    x[3] = 1.0
    x[7:10] = vel_body
    x[10:13] = rate_body
    return x


#: The repository's root.
ROOT = Path(__file__).resolve().parents[1]


def load_example(name: str) -> ModuleType:
    """The module of ``examples/<name>.py`` (examples are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def quiet(fn, *args, **kwargs):
    """Calls fn with Gymnasium's infinite-bound Box warnings silenced."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        warnings.filterwarnings("ignore", message=".*too (low|high).*")
        return fn(*args, **kwargs)


@pytest.fixture(params=ENV_IDS)
def env_id(request) -> str:
    return request.param


@pytest.fixture
def make_vec():
    """`make_vec(id, n, **kw)`, closing every env made at the end of the test."""
    made = []

    def _make(env_id: str, num_envs: int, **kwargs):
        env = gymnasium.make_vec(env_id, num_envs=num_envs, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


@pytest.fixture
def make_env():
    """`make_env(id, **kw)`: `gymnasium.make(...).unwrapped`, closed at the end of the test."""
    made = []

    def _make(env_id: str, **kwargs):
        env = gymnasium.make(env_id, **kwargs)
        made.append(env)
        return env.unwrapped

    yield _make
    for env in made:
        env.close()

"""A plain-NumPy, one-vehicle implementation of the same model and task, as a speed baseline.

`quadshield bench throughput` steps `gymnasium.vector.SyncVectorEnv` over this env next to the Rust
batch. Same model (``docs/model.md``), same RK4 with zero-order hold, same paper scenario and the
same observation layout; it exists only to be measured against (the independent model the tests
check the engine against is ``tests/reference_model.py``).
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

M, ARM, KT, KM = 0.5, 0.175, 1.0, 0.0245
J = np.array([0.0023, 0.0023, 0.004])
G = 9.81
U_MIN, U_MAX = 0.2 * M * G, 0.6 * M * G
DT = 0.05
SPHERE_C, SPHERE_R = np.array([0.0, 1.0, 2.0]), 0.5


def _rotation(q: np.ndarray) -> np.ndarray:
    s, v = q[0], q[1:]
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return (s * s - v @ v) * np.eye(3) + 2 * np.outer(v, v) + 2 * s * vx


def _f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    q, v, w = x[3:7], x[7:10], x[10:13]
    rot = _rotation(q)
    s, qv = q[0], q[1:]
    dq = np.concatenate(([-0.5 * qv @ w], 0.5 * (s * w + np.cross(qv, w))))
    dv = rot.T @ np.array([0, 0, -G]) + np.array([0, 0, KT * u.sum() / M]) - np.cross(w, v)
    tau = np.array(
        [ARM * KT * (u[1] - u[3]), ARM * KT * (u[2] - u[0]), KM * (u[0] - u[1] + u[2] - u[3])]
    )
    dw = (tau - np.cross(w, J * w)) / J
    return np.concatenate((rot @ v, dq, dv, dw))


class NumpyQuadEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (30,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.x = np.zeros(13)
        self.k = 0

    def _obs(self) -> np.ndarray:
        t = self.k * DT
        a = 2 * np.pi * t / 50.0
        ref = np.array([np.cos(a), np.sin(a), 2.0])
        vref = 2 * np.pi / 50.0 * np.array([-np.sin(a), np.cos(a), 0.0])
        rot = _rotation(self.x[3:7])
        d = SPHERE_C - self.x[:3]
        obs = np.concatenate(
            (
                self.x[:3] - ref,
                vref,
                rot.ravel(),
                rot @ self.x[7:10],
                self.x[10:13],
                [self.x[2]],
                d,
                [np.linalg.norm(d) - SPHERE_R],
                [0, 0, 0, 10.0],
            )
        )
        return obs.astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = np.zeros(13)
        self.x[0], self.x[3] = 1.0, 1.0
        self.k = 0
        return self._obs(), {}

    def step(self, action):
        u = U_MIN + 0.5 * (np.clip(action, -1, 1) + 1) * (U_MAX - U_MIN)
        x, h = self.x, DT
        k1 = _f(x, u)
        k2 = _f(x + 0.5 * h * k1, u)
        k3 = _f(x + 0.5 * h * k2, u)
        k4 = _f(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[3:7] /= np.linalg.norm(x[3:7])
        self.x, self.k = x, self.k + 1
        obs = self._obs()
        err = np.linalg.norm(obs[:3])
        crashed = bool(x[2] < 0.0 or np.linalg.norm(x[:3] - SPHERE_C) < SPHERE_R)
        return obs, float(np.exp(-err / 0.5)), crashed, self.k >= 1000, {}

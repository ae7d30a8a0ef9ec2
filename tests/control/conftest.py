"""A tiny stand-in for ``myocollab/CollabAssembly-v0`` (same obs/action/info contract, toy physics)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest


class ToyCollabEnv(gym.Env):  # type: ignore[type-arg]
    """Operator pulls the robot to a target with a spring force; per-axis reward favours v = k0 F.

    obs (6,) = [F, dF] N; action (3,) m/s in +-0.02; ``info["reward_axes"]`` (3,), ``success``,
    ``safety_stop``, ``true_force_n``, ``velocity_achieved``, ``position_m``, ``error_mm``,
    ``insertion_mm``, ``phase``. Terminated on success, truncated after ``max_steps``.
    """

    def __init__(self, mode: str = "assembly", max_steps: int = 120) -> None:
        self.mode = mode
        self.max_steps = max_steps
        self.dt = 0.05
        self.k_n_m = 150.0
        self.k0 = 0.02 / 10.0  # desired admittance: full speed at 10 N
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float64)
        self.action_space = gym.spaces.Box(-0.02, 0.02, (3,), np.float64)

    def _force(self) -> np.ndarray:
        f = np.clip(self.k_n_m * (self.goal - self.p), -15.0, 15.0) + self.np_random.normal(0, 0.2, 3)
        return f

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.p = np.zeros(3)
        if self.mode == "pretrain":
            self.goal = np.array([0.03, 0.0, 0.0])
        else:
            self.goal = self.np_random.uniform(-0.08, 0.08, 3)
        self.t = 0
        self.f = self._force()
        return np.concatenate([self.f, np.zeros(3)]), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        v = np.clip(np.nan_to_num(np.asarray(action, dtype=float)), -0.02, 0.02)
        f_prev = self.f
        self.p = self.p + v * self.dt
        self.t += 1
        if self.mode == "pretrain" and abs(self.goal[0] - self.p[0]) < 0.005:
            self.goal[0] = -self.goal[0]
        self.f = self._force()
        misaligned = (v * f_prev <= 0) & (np.abs(f_prev) > 0.5)
        ra = 2.0 - 2.0 * misaligned - np.abs(v - np.clip(self.k0 * f_prev, -0.02, 0.02)) / 0.02
        err = np.abs(self.goal - self.p)
        success = bool(self.mode == "assembly" and np.all(err < 0.002))
        info = {
            "reward_axes": ra,
            "true_force_n": self.f.copy(),
            "velocity_achieved": v.copy(),
            "position_m": self.p.copy(),
            "error_mm": float(1000 * np.hypot(err[0], err[1])),
            "insertion_mm": 12.0 if success else 0.0,
            "phase": "toy",
            "success": success,
            "safety_stop": False,
        }
        obs = np.concatenate([self.f, self.f - f_prev])
        return obs, float(ra.mean()), success, self.t >= self.max_steps, info


@pytest.fixture
def toy_env_factory() -> Any:
    return lambda mode: ToyCollabEnv(mode)

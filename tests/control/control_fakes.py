"""Stand-ins shared by the control tests."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class EchoController:
    """Records the (force, dforce) it is given and commands force / 1000; ``nonfinite_commands_``
    is a counter the wrappers must pass through."""

    def __init__(self, nonfinite_commands: int = 0) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.resets = 0
        self.nonfinite_commands_ = nonfinite_commands

    def reset(self) -> None:
        self.resets += 1

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.seen.append((f.copy(), df.copy()))
        return f / 1000.0


class ReplayEnv(gym.Env):
    """A stand-in env replaying recorded observations ``[F, dF(, p, v)]`` (one per step; ``extra``: with p, v)."""

    def __init__(self, obs: np.ndarray, extra: bool = False) -> None:
        from myocollab.interfaces import ObsLayout

        self.obs = obs
        self.obs_layout = ObsLayout(extra=extra)
        self.observation_space = gym.spaces.Box(-200.0, 200.0, shape=(obs.shape[1],), dtype=np.float64)
        self.action_space = gym.spaces.Box(-0.02, 0.02, shape=(3,), dtype=np.float64)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: object = None) -> tuple[np.ndarray, dict[str, object]]:
        self.t = 0
        return self.obs[0].copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, object]]:
        self.t += 1
        return self.obs[self.t].copy(), 0.0, self.t == len(self.obs) - 1, False, {}

    def close(self) -> None:
        pass

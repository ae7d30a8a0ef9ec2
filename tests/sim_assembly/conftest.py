"""Fixtures of the assembly-world tests: a stand-in reward until the skill module lands."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest


@dataclass
class StandInTerms:
    comfort: np.ndarray
    smoothness: np.ndarray
    penalty: np.ndarray
    total_axes: np.ndarray
    total: float
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "comfort": self.comfort.tolist(),
            "smoothness": self.smoothness.tolist(),
            "penalty": self.penalty.tolist(),
            "total": self.total,
        }


class StandInReward:
    """Same interface as ``myocollab.skill.reward.ExpertReward``: -2 per misaligned axis."""

    def reset(self) -> None:
        self.n = 0

    def step(self, force_n: np.ndarray, velocity_m_s: np.ndarray) -> StandInTerms:
        pen = np.where(np.asarray(force_n) * np.asarray(velocity_m_s) > 0, 0.0, -2.0)
        z = np.zeros(3)
        axes = 2.0 + pen
        return StandInTerms(z.copy(), z.copy(), pen, axes, float(axes.mean()))


@pytest.fixture
def reward() -> StandInReward:
    r = StandInReward()
    r.reset()
    return r

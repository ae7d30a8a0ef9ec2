"""The environment with the real pieces: participant -> EMG -> ForceSource, and the expert reward."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.assembly import AssemblyConfig
from myocollab.sim.assembly.env import CollabAssemblyEnv

SHORT = AssemblyConfig(time_limit_s=1.0)


class RecordingSource:
    """A ForceSource that remembers what it was fed and answers with a fixed map of EMG RMS."""

    def __init__(self) -> None:
        self.calls: list[tuple[tuple[int, ...], tuple[int, ...]]] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        assert angles is not None
        self.calls.append((emg.shape, angles.shape))
        rms = np.sqrt(np.mean(emg**2, axis=0))
        return np.array([rms[:2].sum(), rms[2:4].sum(), rms[4:].sum()]) * 10.0


def test_estimated_path_feeds_emg_and_angles(reward) -> None:
    src = RecordingSource()
    env = CollabAssemblyEnv(force_source=src, config=SHORT, reward=reward, force_warmup_s=0.0)
    assert env.force_path == "estimated"
    obs0, _ = env.reset(seed=0)
    assert src.resets == 1
    trace = [obs0]
    for _ in range(5):
        obs, _, _, _, info = env.step(np.array([0.005, 0.0, 0.0]))
        trace.append(obs)
    assert src.calls[0] == ((50, 6), (50, 4))  # one 50 ms chunk of 1 kHz EMG and angles per cycle
    assert len(src.calls) == 6
    assert not np.allclose(obs[:3], info["true_force_n"])  # the controller sees the estimate
    env2 = CollabAssemblyEnv(force_source=RecordingSource(), config=SHORT, reward=reward, force_warmup_s=0.0)
    again = [env2.reset(seed=0)[0]] + [env2.step(np.array([0.005, 0.0, 0.0]))[0] for _ in range(5)]
    np.testing.assert_allclose(np.asarray(trace), np.asarray(again))


def test_estimated_path_warms_up_the_estimator_at_reset(reward) -> None:
    src = RecordingSource()
    env = CollabAssemblyEnv(force_source=src, config=SHORT, reward=reward, force_warmup_s=0.5)
    env.reset(seed=0)
    assert src.resets == 1 and len(src.calls) == 10 + 1  # 0.5 s of 50 ms chunks, then t = 0
    with pytest.raises(ValueError, match="force_warmup_s"):
        CollabAssemblyEnv(force_source=src, reward=reward, force_warmup_s=-1.0)


def test_default_expert_reward_and_criteria() -> None:
    pytest.importorskip("myocollab.skill.reward")
    env = CollabAssemblyEnv(config=SHORT)  # default criteria from simulated demos (cached)
    obs, _ = env.reset(seed=0)
    obs, r, _, _, info = env.step(np.array([0.01, 0.0, 0.0]))
    assert np.isfinite(r)
    assert info["reward_axes"].shape == (3,)
    assert {"comfort", "smoothness", "penalty", "total"} <= set(info["reward_terms"])
    # a velocity against the operator's force is penalised on that axis (Eq. 18, R_a = 2)
    env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(np.array([0.01, 0.0, 0.0]))
    sign = np.sign(obs[:3])
    _, r_with, _, _, i_with = env.step(0.01 * sign)
    _, r_against, _, _, i_against = env.step(-0.01 * sign)
    assert r_against < r_with


class ConstantSource:
    def __init__(self, f: float) -> None:
        self.f = f

    def reset(self) -> None:
        pass

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        return np.array([self.f, 0.0, 0.0])


def test_implausible_estimate_is_a_safety_stop(reward) -> None:
    env = CollabAssemblyEnv(force_source=ConstantSource(60.0), config=SHORT, reward=reward, force_warmup_s=0.0)
    env.reset(seed=0)
    _, _, term, trunc, info = env.step(np.zeros(3))
    assert term and info["safety_stop"] and info["safety_reason"] == "estimated_force"
    assert env.trial_record().meta["safety_reason"] == "estimated_force"
    cfg = AssemblyConfig(time_limit_s=1.0, stop_on_estimated_force=False)
    env = CollabAssemblyEnv(force_source=ConstantSource(60.0), config=cfg, reward=reward, force_warmup_s=0.0)
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.zeros(3))
    assert not term and not info["safety_stop"] and info["safety_reason"] is None

"""The environment records the participant's signals per trial (force-model evaluation on task trials)."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward


def test_trial_recording_holds_warmup_and_every_cycle() -> None:
    env = CollabAssemblyEnv(participant_seed=1, record_signals=True, reward=NullReward(), force_warmup_s=0.5)
    env.reset(seed=3)
    for _ in range(6):
        _, _, term, trunc, info = env.step(np.array([0.02, 0.0, 0.0]))
    rec = env.trial_recording()
    # warm-up (10 cycles) + the observation at reset + 6 steps, 50 samples each at 1 kHz
    assert rec.fs_hz == 1000.0 and rec.n_samples == (10 + 1 + 6) * 50
    assert rec.emg.shape == (rec.n_samples, 6) and rec.angles.shape == (rec.n_samples, 4)
    assert rec.force.shape == (rec.n_samples, 3) and np.all(np.isfinite(rec.emg))
    assert rec.meta["warmup_s"] == 0.5 and rec.meta["force_path"] == "true"
    # the true-force path still shows the controller the true force plus noise, not an estimate
    assert info["true_force_n"].shape == (3,)
    env.reset(seed=3)
    again = env.trial_recording()
    assert again.n_samples == 11 * 50  # a reset starts a new recording
    np.testing.assert_array_equal(again.emg, rec.emg[: again.n_samples])  # same seed, same trial


def test_trial_recording_needs_the_option() -> None:
    env = CollabAssemblyEnv(participant_seed=1, reward=NullReward())
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="record_signals"):
        env.trial_recording()

"""Fixtures of the data tests: a synthetic recording shaped like the simulated participant's."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from myocollab.data.recording import Recording


def make_recording(
    n: int = 2000,
    fs_hz: float = 1000.0,
    n_emg: int = 6,
    angles: bool = True,
    force: bool = True,
    seed: int = 0,
) -> Recording:
    """1 kHz, 6-ch EMG (mV), 4 angles (deg), 3 forces (N): a stand-in for the simulator's output."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs_hz
    env = 0.2 + 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None]
    emg = rng.normal(size=(n, n_emg)) * env
    ang = np.stack([60 + 40 * np.sin(2 * np.pi * 0.3 * t + k) for k in range(4)], axis=1) if angles else None
    frc = np.stack([10 * np.sin(2 * np.pi * 0.2 * t + k) for k in range(3)], axis=1) + rng.normal(size=(n, 3)) * 0.1 \
        if force else None
    return Recording(
        t=t, emg=emg, fs_hz=fs_hz, angles=ang, force=frc,
        meta={"participant": "sim-01", "session": "s1", "seed": seed, "params": {"gain": [1.0, 2.5]}},
    )


@pytest.fixture
def recording_factory() -> Callable[..., Recording]:
    return make_recording


@pytest.fixture
def sim_recording() -> Recording:
    return make_recording()

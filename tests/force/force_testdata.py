"""Small synthetic sessions and tiny hyperparameters shared by the force tests."""

from __future__ import annotations

from typing import Any

import numpy as np


def synthetic_recording(
    seconds: float = 20.0,
    seed: int = 0,
    *,
    n_channels: int = 6,
    n_angles: int = 4,
    n_forces: int = 3,
    fs_hz: float = 400.0,
) -> Any:
    """A small EMG/angle/force session: force depends on muscle activations and posture.

    ``seed`` varies the session (activations, postures, noise); the activation-to-force mixing
    (the "person") is the same for every seed of a given shape.
    """
    from myocollab.data.recording import Recording

    person = np.random.default_rng(1000 + n_channels * 10 + n_forces)
    mix = person.standard_normal((n_forces, n_channels)) * 10.0
    rng = np.random.default_rng(seed)
    n = int(seconds * fs_hz)
    t = np.arange(n) / fs_hz
    # independent, smooth (~1 Hz) activations in (0.1, 0.9)
    from scipy.signal import lfilter

    alpha = 2 * np.pi * 1.0 / fs_hz
    raw = rng.standard_normal((n, n_channels))
    smooth = lfilter([alpha], [1, alpha - 1], lfilter([alpha], [1, alpha - 1], raw, axis=0), axis=0)
    act = 0.5 + 0.4 * np.tanh(smooth / (smooth.std(axis=0) + 1e-12))
    emg = act * rng.standard_normal((n, n_channels)) * 0.2
    ang = np.empty((n, n_angles))
    for a in range(n_angles):
        ang[:, a] = 40.0 * np.sin(2 * np.pi * rng.uniform(0.05, 0.2) * t + rng.uniform(0, 6.3))
    post = np.cos(np.deg2rad(ang[:, :1])) if n_angles else np.ones((n, 1))
    force = (act @ mix.T) * post + 0.1 * rng.standard_normal((n, n_forces))
    return Recording(t=t, emg=emg, fs_hz=fs_hz, angles=ang if n_angles else None, force=force,
                     meta={"session": f"synthetic-{seed}"})


def small_feature_config() -> Any:
    from myocollab.config import FeatureConfig

    return FeatureConfig(rms_window=16, lpf_zeta=0.05, model_rate_hz=100.0, denoise=False)


#: Tiny network / schedule used across the force tests.
TINY: dict[str, Any] = dict(hidden_size=8, graph_dim=3, aga_hidden=8, epochs=3, batch_size=8, window_s=1.0, stride_s=1.0)

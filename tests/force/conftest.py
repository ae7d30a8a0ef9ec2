"""Force-test set-up: one torch thread, and stand-ins for upstream modules not yet in the tree.

The stand-ins implement the interfaces named in the force task (``signals.features``,
``signals.normalize``, ``data.splits``) with the same math, and are only installed when the real
module cannot be imported; once the owners' modules land the tests run against them.
"""

from __future__ import annotations

import importlib
import sys
import types

import numpy as np
import pytest
import torch

torch.set_num_threads(1)


def _missing(name: str) -> bool:
    try:
        importlib.import_module(name)
        return False
    except ImportError:
        return True


def _install(name: str, module: types.ModuleType) -> None:
    sys.modules[name] = module
    parent, _, child = name.rpartition(".")
    setattr(importlib.import_module(parent), child, module)


if _missing("myocollab.signals.features"):
    mod = types.ModuleType("myocollab.signals.features")

    class StreamingFeatures:
        """Stand-in: moving RMS (Eq. 1, zero history before the start) then the low-pass (Eq. 2)."""

        def __init__(self, cfg, n_channels, fs_hz):  # type: ignore[no-untyped-def]
            self.cfg, self.c = cfg, n_channels
            self.reset()

        def reset(self) -> None:
            self.buf = np.zeros((self.cfg.rms_window, self.c))
            self.lpf = np.zeros(self.c)

        def process(self, chunk):  # type: ignore[no-untyped-def]
            x = np.asarray(chunk, dtype=float).reshape(-1, self.c)
            out = np.empty_like(x)
            z = self.cfg.lpf_zeta
            for i in range(x.shape[0]):
                self.buf = np.roll(self.buf, -1, axis=0)
                self.buf[-1] = x[i] ** 2
                rms = np.sqrt(self.buf.mean(axis=0))
                self.lpf = z * rms + (1 - z) * self.lpf
                out[i] = self.lpf
            return out

    def extract_features(emg, fs_hz, cfg):  # type: ignore[no-untyped-def]
        emg = np.asarray(emg, dtype=float)
        return StreamingFeatures(cfg, emg.shape[1], fs_hz).process(emg)

    def decimate(x, factor):  # type: ignore[no-untyped-def]
        return np.asarray(x)[factor - 1 :: factor]

    class StreamingDecimator:
        def __init__(self, factor):  # type: ignore[no-untyped-def]
            self.factor = factor
            self.reset()

        def reset(self) -> None:
            self.count = 0

        def process(self, chunk):  # type: ignore[no-untyped-def]
            chunk = np.asarray(chunk)
            idx = np.arange(chunk.shape[0]) + self.count
            self.count += chunk.shape[0]
            return chunk[(idx % self.factor) == self.factor - 1]

    mod.StreamingFeatures = StreamingFeatures  # type: ignore[attr-defined]
    mod.extract_features = extract_features  # type: ignore[attr-defined]
    mod.decimate = decimate  # type: ignore[attr-defined]
    mod.StreamingDecimator = StreamingDecimator  # type: ignore[attr-defined]
    _install("myocollab.signals.features", mod)

if _missing("myocollab.signals.normalize"):
    mod = types.ModuleType("myocollab.signals.normalize")

    class Normaliser:
        """Stand-in: per-column z-score."""

        def fit(self, x):  # type: ignore[no-untyped-def]
            x = np.asarray(x, dtype=float)
            self.mean_ = x.mean(axis=0)
            self.std_ = np.where(x.std(axis=0) > 1e-12, x.std(axis=0), 1.0)
            return self

        def transform(self, x):  # type: ignore[no-untyped-def]
            return (np.asarray(x, dtype=float) - self.mean_) / self.std_

        def to_dict(self):  # type: ignore[no-untyped-def]
            return {"mean": self.mean_.tolist(), "std": self.std_.tolist()}

        @classmethod
        def from_dict(cls, d):  # type: ignore[no-untyped-def]
            n = cls()
            n.mean_, n.std_ = np.asarray(d["mean"]), np.asarray(d["std"])
            return n

    mod.Normaliser = Normaliser  # type: ignore[attr-defined]
    _install("myocollab.signals.normalize", mod)

if _missing("myocollab.data.splits"):
    mod = types.ModuleType("myocollab.data.splits")

    def chronological_split(n, fractions, gap=0):  # type: ignore[no-untyped-def]
        a = int(round(n * fractions[0]))
        b = int(round(n * (fractions[0] + fractions[1])))
        return slice(0, a), slice(min(a + gap, n), b), slice(min(b + gap, n), n)

    mod.chronological_split = chronological_split  # type: ignore[attr-defined]
    _install("myocollab.data.splits", mod)


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def synthetic_recording(
    seconds: float = 20.0,
    seed: int = 0,
    *,
    n_channels: int = 6,
    n_angles: int = 4,
    n_forces: int = 3,
    fs_hz: float = 400.0,
):  # type: ignore[no-untyped-def]
    """A small EMG/angle/force session: force depends on muscle activations and posture."""
    from myocollab.data.recording import Recording

    rng = np.random.default_rng(seed)
    n = int(seconds * fs_hz)
    t = np.arange(n) / fs_hz
    act = np.empty((n, n_channels))
    for c in range(n_channels):
        f = rng.uniform(0.1, 0.4)
        act[:, c] = 0.5 + 0.4 * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3))
    emg = act * rng.standard_normal((n, n_channels)) * 0.2
    ang = np.empty((n, n_angles))
    for a in range(n_angles):
        ang[:, a] = 40.0 * np.sin(2 * np.pi * rng.uniform(0.05, 0.2) * t + rng.uniform(0, 6.3))
    mix = rng.standard_normal((n_forces, n_channels)) * 10.0
    post = np.cos(np.deg2rad(ang[:, :1])) if n_angles else np.ones((n, 1))
    force = (act @ mix.T) * post + 0.1 * rng.standard_normal((n, n_forces))
    return Recording(t=t, emg=emg, fs_hz=fs_hz, angles=ang if n_angles else None, force=force,
                     meta={"session": f"synthetic-{seed}"})


def small_feature_config():  # type: ignore[no-untyped-def]
    from myocollab.config import FeatureConfig

    return FeatureConfig(rms_window=16, lpf_zeta=0.05, model_rate_hz=100.0, denoise=False)


#: Tiny network / schedule used across the force tests.
TINY = dict(hidden_size=8, graph_dim=3, aga_hidden=8, epochs=3, batch_size=8, window_s=1.0, stride_s=1.0)

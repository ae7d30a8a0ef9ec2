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

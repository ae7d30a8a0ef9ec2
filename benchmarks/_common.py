"""Pieces the benchmark scripts share (imported as a sibling module when a script runs)."""

from __future__ import annotations

import numpy as np


class RmsForceSource:
    """Trivial ForceSource: force = W @ RMS(emg chunk). For timing the EMG path only."""

    def __init__(self, n_channels: int = 6) -> None:
        self.w = np.random.default_rng(0).normal(0.0, 5.0, size=(3, n_channels))

    def reset(self) -> None:
        pass

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        if emg.shape[0] == 0:
            return np.zeros(3)
        return np.asarray(self.w @ np.sqrt(np.mean(emg * emg, axis=0)))

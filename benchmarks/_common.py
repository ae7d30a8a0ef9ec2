"""Pieces the benchmark scripts share (imported as a sibling module when a script runs)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def per_call_us(fn: Callable[[], object], calls: int, repeats: int) -> tuple[list[float], list[float]]:
    """Wall-clock and CPU microseconds per call, one value per repeat of ``calls`` calls (after a warm-up)."""
    for _ in range(min(calls, 200)):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(calls):
            fn()
        wall.append((time.perf_counter() - t0) / calls * 1e6)
        cpu.append((time.process_time() - c0) / calls * 1e6)
    return wall, cpu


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


def plain_numpy_step(stepper, lag, ang, state):  # type: ignore[no-untyped-def]
    """The previous ``NumpyStep.step`` in plain numpy (numpy encoder, LSTM cells and head): the
    plain-numpy reference of the benchmarks. ``stepper`` a ``force.nets.NumpyStep``; ``lag``
    (C, d1), ``ang`` (A,), ``state`` a list of (h, c) per layer; returns (force (K,)
    normalised, new state), the compiled step's signature."""
    from scipy.special import expit

    x = stepper.encode(lag, ang)
    hsz, new = stepper.hidden, []
    for (w, b), (h, c) in zip(stepper.layers, state, strict=True):
        g = w @ np.concatenate((x, h)) + b
        sig = expit(g)
        c = sig[hsz : 2 * hsz] * c + sig[:hsz] * np.tanh(g[2 * hsz : 3 * hsz])
        h = sig[3 * hsz :] * np.tanh(c)
        new.append((h, c))
        x = h
    return stepper.w_f @ x + stepper.b_f, new

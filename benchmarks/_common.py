"""Pieces the benchmark scripts share (imported as a sibling module when a script runs)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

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


def write_profile(name: str, label: str, setup_note: str, fn: Callable[[], str], out: Path, script: str,
                  head_chars: int | None = 6000) -> str:
    """Run ``fn`` under pyinstrument and write ``out/profile_<name>[_<label>].txt``: a header (the
    command ``nice -n 5 .venv/bin/python benchmarks/<script> <argv>``, date, load before/after,
    ``setup_note``, ``fn``'s description of the work and its wall time) and the profile text.
    Prints the header and the first ``head_chars`` characters of the profile (all when None);
    returns the header."""
    from pyinstrument import Profiler

    load0 = os.getloadavg()
    prof = Profiler(interval=0.0002)
    t0 = time.perf_counter()
    prof.start()
    what = fn()
    prof.stop()
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    text = prof.output_text(unicode=False, color=False, show_all=False)
    suffix = f"_{label}" if label else ""
    cmd = f"nice -n 5 .venv/bin/python benchmarks/{script} " + " ".join(sys.argv[1:])
    head = (
        f"# profile: {name}{suffix}\n# command: {cmd}\n# date: {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n"
        f"# load average before {load0[0]:.2f}, after {load1[0]:.2f} (2 cores shared with other agents)\n"
        f"# {setup_note}\n# profiled work: {what}; wall {wall:.2f} s under the profiler\n\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / f"profile_{name}{suffix}.txt").write_text(head + text)
    print(head + (text if head_chars is None else text[:head_chars]))
    return head

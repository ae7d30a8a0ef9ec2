"""Pieces the benchmark scripts share (imported as a sibling module when a script runs)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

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


def steal_ms() -> float:
    """CPU time the hypervisor gave to others while this VM's CPUs wanted to run (the ``steal``
    column of ``/proc/stat``, all CPUs, cumulative), ms; -1 where unavailable. ``/proc/stat``
    counts in clock ticks (10 ms here), so a difference over a short run is quantised to 10 ms. A
    guest cannot schedule around it: a cycle during which the host runs something else is late
    whatever the loop does."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return float(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return -1.0


def run_queue_wait_ns(fd: int) -> int:
    """Time the thread whose ``/proc/thread-self/schedstat`` ``fd`` is open on has waited on a run
    queue while runnable (the file's 2nd field), ns."""
    return int(os.pread(fd, 128, 0).split()[1])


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
                  head_chars: int | None = 6000, interval_s: float = 0.0002, preamble: str = "") -> str:
    """Run ``fn`` under pyinstrument (sampling every ``interval_s``) and write
    ``out/profile_<name>[_<label>].txt``: a header (the command ``nice -n 5 .venv/bin/python
    benchmarks/<script> <argv>``, date, load before/after, ``setup_note``, ``fn``'s description
    of the work and its wall time), ``preamble`` (text measured before, e.g. call counts) and the
    profile text. Prints the header, the preamble and the first ``head_chars`` characters of the
    profile (all when None); returns the header."""
    from pyinstrument import Profiler

    load0 = os.getloadavg()
    prof = Profiler(interval=interval_s)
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
    pre = f"{preamble}\n\n## pyinstrument\n\n" if preamble else ""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"profile_{name}{suffix}.txt").write_text(head + pre + text)
    print(head + pre + (text if head_chars is None else text[:head_chars]))
    return head


def profiled_loop(make_clock: Callable[[], Any], cycle_s: float):  # type: ignore[no-untyped-def]
    """The online loop the profiles run, on ``make_clock()`` (made after the fit): an AGA-TGNN force model (3 training epochs
    on ``Participant(0)``'s 60 s session 0; speed does not depend on accuracy) on looping sources
    of its 20 s session 1, the fuzzy classifier, ADC, safety and a kinematic robot."""
    import torch

    from myocollab.force.registry import make_estimator
    from myocollab.force.streaming import StreamingForceEstimator
    from myocollab.runtime.config import ControllerConfig
    from myocollab.runtime.factory import build_controller
    from myocollab.runtime.loop import OnlineLoop
    from myocollab.runtime.robot import KinematicRobot
    from myocollab.runtime.sources import ArraySource
    from myocollab.sim.participant import Participant

    torch.set_num_threads(1)
    train = Participant(0).simulate_session(60.0, 0)
    test = Participant(0).simulate_session(20.0, 1)
    model = make_estimator("aga-tgnn", epochs=3).fit(train)
    clock = make_clock()
    ctrl, classifier = build_controller(ControllerConfig(), cycle_s, 0.02)
    return OnlineLoop(
        emg=ArraySource(test.emg, test.fs_hz, clock, 0.0, "emg", loop=True),
        angles=ArraySource(test.angles, test.fs_hz, clock, 0.0, "angles", loop=True),  # type: ignore[arg-type]
        force_source=StreamingForceEstimator(model),
        controller=ctrl,
        classifier=classifier,
        robot=KinematicRobot(clock),
        clock=clock,
        cycle_s=cycle_s,
    )

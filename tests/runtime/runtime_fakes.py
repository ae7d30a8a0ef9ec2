"""Small stand-ins for the runtime tests: a chunking-invariant force source and a tiny world."""

from __future__ import annotations

import numpy as np

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.sources import ArraySource, Chunk


class EMAForce:
    """Per-sample exponential average of rectified EMG, mapped linearly to a force (N).

    Same result for any chunking of the input (per-sample recursion), like the real estimator.
    Angles scale the force by (1 + angle[0] / 1000) so their alignment matters.
    """

    def __init__(self, alpha: float = 0.01, gain_n_per_mv: float = 20.0) -> None:
        self.alpha = alpha
        self.gain = gain_n_per_mv
        self.reset()

    def reset(self) -> None:
        self.state: np.ndarray | None = None
        self.scale = 1.0
        self.n_calls = 0

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        self.n_calls += 1
        x = np.abs(np.asarray(emg, dtype=np.float64))
        if self.state is None:
            self.state = np.zeros(x.shape[1])
        for i in range(x.shape[0]):
            self.state = (1 - self.alpha) * self.state + self.alpha * x[i]
        if angles is not None and angles.shape[0]:
            self.scale = 1.0 + float(angles[-1, 0]) / 1000.0
        s = self.state
        return self.gain * self.scale * np.array([s[0] - s[1], s[2] - s[3], s[4] - s[5]])


class ProportionalController:
    """v = k * F (m/s per N), a transparent stand-in for ADC."""

    def __init__(self, k: float = 0.002) -> None:
        self.k = k

    def reset(self) -> None:
        pass

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        return self.k * np.asarray(force_n, dtype=np.float64)


def emg_signal(n: int, seed: int = 0, n_channels: int = 6) -> np.ndarray:
    """Noise whose amplitude differs per channel and slowly varies (mV)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    amp = 0.2 + 0.15 * np.sin(2 * np.pi * 0.3 * t[:, None] + np.arange(n_channels)[None, :])
    return amp * rng.standard_normal((n, n_channels))


def chunk(x: np.ndarray, t0: float, fs: float = 1000.0) -> Chunk:
    return Chunk(np.asarray(x, dtype=np.float64), t0 + np.arange(len(x)) / fs)


def tiny_world(seconds: float = 2.0, seed: int = 0, cycle_s: float = 0.05, with_angles: bool = True, **kw):
    """A loop over paced arrays on a fake clock (``clock=``, default ``FakeClock(0.0)``); returns (loop, clock, robot)."""
    clock = kw.pop("clock", None) or FakeClock(0.0)
    n = int(seconds * 1000) + 1
    emg = ArraySource(emg_signal(n, seed), 1000.0, clock, name="emg")
    angles = None
    if with_angles:
        ang = np.column_stack([90 + 10 * np.sin(np.arange(n) / 500.0)] + [np.zeros(n)] * 3)
        angles = ArraySource(ang, 1000.0, clock, name="angles")
    robot = KinematicRobot(clock)
    loop = OnlineLoop(
        emg=emg,
        angles=angles,
        force_source=kw.pop("force_source", EMAForce()),
        controller=kw.pop("controller", ProportionalController()),
        robot=robot,
        clock=clock,
        cycle_s=cycle_s,
        **kw,
    )
    return loop, clock, robot

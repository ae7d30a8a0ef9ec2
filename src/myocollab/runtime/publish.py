"""Publish data into LSL in real time, for running the loop without hardware.

* :func:`publish_recording` plays a :class:`~myocollab.data.recording.Recording` (EMG, angles
  and, when present, force) into three outlets at its sample rate.
* :class:`ParticipantPublisher` runs the simulated participant
  (``sim.participant.Participant(seed).stream(session_seed)``) block by block. Its hand either
  follows a smooth force pattern with a compliant hand (``mode="pattern"``), or is held on the
  robot and pushes toward alternating targets while moving with the velocity the runtime
  commands (``mode="guiding"``, closed loop through the ``myocollab_velocity_cmd`` stream).

Both pace themselves on :func:`time.perf_counter` and stop after ``seconds`` or when the
``stop`` event is set. Stream names are those of :mod:`myocollab.runtime.config`.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from myocollab.config import ANGLE_NAMES, FORCE_NAMES
from myocollab.data.recording import Recording
from myocollab.runtime.config import (
    ANGLE_STREAM_NAME,
    EMG_STREAM_NAME,
    TRUE_FORCE_STREAM_NAME,
    VELOCITY_OUT_STREAM_NAME,
)
from myocollab.runtime.lsl import make_outlet

log = logging.getLogger("myocollab.runtime")

#: Samples pushed per block (10 ms at 1 kHz).
BLOCK_S = 0.01


@dataclass(frozen=True)
class Outlets:
    """The three outlets a publisher feeds."""

    emg: Any
    angles: Any
    force: Any | None


def make_outlets(
    n_emg: int,
    fs_hz: float,
    emg_names: tuple[str, ...] | None = None,
    angle_names: tuple[str, ...] = ANGLE_NAMES,
    with_force: bool = True,
    prefix: str = "",
) -> Outlets:
    """EMG (mV), angle (deg) and force (N) outlets named as the default configuration expects."""
    emg_names = emg_names or tuple(f"emg{i + 1}" for i in range(n_emg))
    return Outlets(
        emg=make_outlet(prefix + EMG_STREAM_NAME, "EMG", emg_names, "mV", fs_hz),
        angles=make_outlet(prefix + ANGLE_STREAM_NAME, "Angles", angle_names, "deg", fs_hz),
        force=make_outlet(prefix + TRUE_FORCE_STREAM_NAME, "Force", FORCE_NAMES, "N", fs_hz) if with_force else None,
    )


def _push(outlet: Any, x: np.ndarray, t_last: float) -> None:
    outlet.push_chunk(np.ascontiguousarray(x, dtype=np.float32), t_last)


def publish_recording(
    rec: Recording,
    seconds: float | None = None,
    loop: bool = False,
    stop: threading.Event | None = None,
    prefix: str = "",
    progress: Any = None,
) -> int:
    """Play ``rec`` into LSL in real time; returns the number of samples pushed.

    Parameters
    ----------
    rec : Recording
        Must have angles when the loop's force model needs them (a warning otherwise).
    seconds : float, optional
        Stop after this much time (default: the recording's duration, or forever with ``loop``).
    loop : bool
        Start again at the end.
    stop : threading.Event, optional
        Set it to stop early.
    prefix : str
        Prefix for the stream names (tests run publishers side by side).
    progress : callable, optional
        Called with the seconds published so far after each block.
    """
    from myocollab.runtime.lsl import local_clock

    if rec.angles is None:
        log.warning("recording has no joint angles; publishing zeros on the angle stream")
    angles = rec.angles if rec.angles is not None else np.zeros((rec.n_samples, len(ANGLE_NAMES)))
    force = rec.force if rec.force is not None and rec.force.shape[1] == 3 else None
    outs = make_outlets(rec.n_channels, rec.fs_hz, rec.emg_names, rec.angle_names or ANGLE_NAMES, force is not None, prefix)
    total = rec.n_samples if not loop else None
    limit = int(round(seconds * rec.fs_hz)) if seconds is not None else total
    block = max(1, int(round(BLOCK_S * rec.fs_hz)))
    t0_wall = time.perf_counter()
    t0_lsl = local_clock()
    sent = 0
    while (limit is None or sent < limit) and not (stop is not None and stop.is_set()):
        due = int((time.perf_counter() - t0_wall) * rec.fs_hz) + 1
        if limit is not None:
            due = min(due, limit)
        if due > sent:
            idx = np.arange(sent, due) % rec.n_samples
            t_last = t0_lsl + (due - 1) / rec.fs_hz
            _push(outs.emg, rec.emg[idx], t_last)
            _push(outs.angles, angles[idx], t_last)
            if outs.force is not None and force is not None:
                _push(outs.force, force[idx], t_last)
            sent = due
            if progress is not None:
                progress(sent / rec.fs_hz)
        time.sleep(min(block / rec.fs_hz, 0.005))
    return sent


class ForcePattern:
    """A smooth, seeded hand-force pattern: per axis a sum of two slow sines (N).

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws phases and frequencies.
    amplitude_n : float
        Peak force per axis, N.
    """

    def __init__(self, rng: np.random.Generator, amplitude_n: float = 8.0) -> None:
        self.freq_hz = rng.uniform(0.05, 0.25, size=(2, 3))
        self.phase = rng.uniform(0, 2 * np.pi, size=(2, 3))
        self.amplitude_n = float(amplitude_n)

    def __call__(self, t_s: float) -> np.ndarray:
        s = np.sin(2 * np.pi * self.freq_hz * t_s + self.phase)
        return self.amplitude_n * 0.5 * s.sum(axis=0)


class ParticipantPublisher:
    """The simulated participant, published into LSL block by block.

    Parameters
    ----------
    seed : int
        Participant (body) seed.
    session_seed : int
        Session seed (noise, pattern).
    mode : str
        ``"pattern"`` or ``"guiding"`` (see the module docstring).
    hand_start_m : array_like, shape (3,), m
        Start of the hand in the robot base frame.
    damping_n_s_m : float
        Hand compliance for ``"pattern"``: the hand moves at F / damping.
    gain_n_m : float
        ``"guiding"``: force toward the target per metre of distance (clipped at 10 N).
    prefix : str
        Prefix of the stream names.
    """

    def __init__(
        self,
        seed: int = 0,
        session_seed: int = 0,
        mode: str = "pattern",
        hand_start_m: np.ndarray | None = None,
        damping_n_s_m: float = 400.0,
        gain_n_m: float = 80.0,
        prefix: str = "",
    ) -> None:
        if mode not in ("pattern", "guiding"):
            raise ValueError(f"mode must be 'pattern' or 'guiding', got {mode!r}")
        from myocollab.sim.participant import Participant  # type: ignore[attr-defined]

        self.participant = Participant(seed)
        self.stream = self.participant.stream(session_seed)
        self.fs_hz = float(getattr(self.stream, "fs_hz", getattr(self.participant, "fs_hz", 1000.0)))
        rng = np.random.default_rng([seed, session_seed, 7])
        self.pattern = ForcePattern(rng)
        self.mode = mode
        self.hand_m = np.asarray(hand_start_m if hand_start_m is not None else [0.35, 0.0, 0.0], dtype=np.float64)
        self.hand_start_m = self.hand_m.copy()
        self.targets_m = [self.hand_start_m + np.array([0.0, dy, 0.0]) for dy in (0.15, -0.15)]
        self.damping = float(damping_n_s_m)
        self.gain = float(gain_n_m)
        self.prefix = prefix
        self._target = 0
        self._vel_inlet: Any = None

    def _robot_velocity(self) -> np.ndarray | None:
        from myocollab.runtime.lsl import pylsl

        if self._vel_inlet is None:
            infos = pylsl.resolve_byprop("name", self.prefix + VELOCITY_OUT_STREAM_NAME, 1, 0.0)
            if not infos:
                return None
            self._vel_inlet = pylsl.StreamInlet(infos[0], max_buflen=2, recover=False, as_numpy=True)
        try:
            x, ts = self._vel_inlet.pull_chunk(timeout=0.0)
        except Exception:
            self._vel_inlet = None
            return None
        if len(ts) == 0:
            return None
        return np.asarray(x, dtype=np.float64)[-1]

    def hand_force(self, t_s: float) -> np.ndarray:
        """The force the hand produces at time ``t_s`` (N)."""
        if self.mode == "pattern":
            return self.pattern(t_s)
        target = self.targets_m[self._target]
        err = target - self.hand_m
        if np.linalg.norm(err) < 0.01:
            self._target = 1 - self._target
        f = self.gain * err
        n = np.linalg.norm(f)
        return f * (10.0 / n) if n > 10.0 else f

    def run(self, seconds: float, stop: threading.Event | None = None, progress: Any = None) -> int:
        """Publish for ``seconds`` (real time); returns samples pushed."""
        from myocollab.runtime.lsl import local_clock

        probe = self.stream.step(self.hand_m, np.zeros(3), 1)
        n_emg = int(np.asarray(probe.emg).shape[1])
        outs = make_outlets(n_emg, self.fs_hz, prefix=self.prefix)
        block = max(1, int(round(BLOCK_S * self.fs_hz)))
        limit = int(round(seconds * self.fs_hz))
        t0_wall = time.perf_counter()
        t0_lsl = local_clock()
        sent = 0
        v_robot = np.zeros(3)
        while sent < limit and not (stop is not None and stop.is_set()):
            due = min(limit, int((time.perf_counter() - t0_wall) * self.fs_hz) + 1)
            while due - sent >= block or (due == limit and due > sent):
                n = min(block, due - sent)
                t_s = sent / self.fs_hz
                f = self.hand_force(t_s)
                if self.mode == "pattern":
                    self.hand_m = self.hand_m + f / self.damping * (n / self.fs_hz)
                else:
                    v = self._robot_velocity()
                    if v is not None:
                        v_robot = v
                    self.hand_m = self.hand_m + v_robot * (n / self.fs_hz)
                ch = self.stream.step(self.hand_m, f, n)
                t_last = t0_lsl + (sent + n - 1) / self.fs_hz
                _push(outs.emg, np.asarray(ch.emg), t_last)
                _push(outs.angles, np.asarray(ch.angles_deg), t_last)
                if outs.force is not None:
                    _push(outs.force, np.asarray(ch.force_produced_n), t_last)
                sent += n
            if progress is not None:
                progress(sent / self.fs_hz)
            time.sleep(0.002)
        return sent

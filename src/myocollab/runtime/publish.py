"""Publish data into LSL in real time, for running the loop without hardware.

* :func:`publish_recording` plays a :class:`~myocollab.data.recording.Recording` (EMG, angles
  and, when present, force) into three outlets at its sample rate.
* :class:`ParticipantPublisher` runs the simulated participant
  (``sim.participant.Participant(seed).stream(session_seed)``) chunk by chunk: the free-guiding
  protocol or a simple force pattern, with the hand moved by the protocol's admittance or, with
  ``follow=True``, by the velocity the runtime commands (closed loop through LSL).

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

from myocollab.config import ANGLE_NAMES, EMG_FS_HZ, FORCE_NAMES
from myocollab.data.recording import Recording
from myocollab.runtime.config import (
    ANGLE_STREAM_NAME,
    EMG_STREAM_NAME,
    FORCE_SENSOR_STREAM_NAME,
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
        force=make_outlet(prefix + FORCE_SENSOR_STREAM_NAME, "Force", FORCE_NAMES, "N", fs_hz) if with_force else None,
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
    """The simulated participant, published into LSL chunk by chunk in real time.

    Parameters
    ----------
    seed : int
        Participant (body) seed.
    session_seed : int
        Session seed (electrodes, noise, the demanded forces).
    mode : str
        Where the hand force comes from: ``"free-guiding"`` (the participant's free-guiding
        protocol, ``sim.participant.protocol.FreeGuidingProtocol``, as in
        ``Participant.simulate_session``) or ``"pattern"`` (:class:`ForcePattern`, two slow
        sines per axis).
    follow : bool
        False: the hand moves as the protocol's admittance robot lets it (open loop).
        True: the hand rides on the robot, moving with the velocity the runtime commands on the
        ``myocollab_velocity_cmd`` stream (closed loop; at rest until that stream appears).
    prefix : str
        Prefix of the stream names.
    """

    def __init__(
        self,
        seed: int = 0,
        session_seed: int = 0,
        mode: str = "free-guiding",
        follow: bool = False,
        prefix: str = "",
        fs_hz: float = EMG_FS_HZ,
    ) -> None:
        if mode not in ("free-guiding", "pattern"):
            raise ValueError(f"mode must be 'free-guiding' or 'pattern', got {mode!r}")
        from myocollab.sim.participant import Participant
        from myocollab.sim.participant.protocol import AdmittanceRobot, FreeGuidingProtocol

        self.participant = Participant(seed)
        self.stream = self.participant.stream(session_seed, fs_hz)
        self.fs_hz = float(fs_hz)
        cfg = self.participant.config
        self.chunk = int(cfg.samples_per_solve(fs_hz))
        rng = np.random.default_rng([seed, session_seed, 0x5EED])
        self.protocol = FreeGuidingProtocol(cfg, rng)
        self.pattern = ForcePattern(rng)
        self.admittance = AdmittanceRobot(cfg)
        self.mode = mode
        self.follow = follow
        self.hand_m = self.participant.workspace_center_m
        self.prefix = prefix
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
        except Exception:  # the runtime went away: hold still until it is back
            self._vel_inlet = None
            return np.zeros(3)
        if len(ts) == 0:
            return None
        return np.asarray(x, dtype=np.float64)[-1]

    def demand(self, t_s: float) -> np.ndarray:
        """The hand force the participant wants to produce at ``t_s`` (N)."""
        if self.mode == "pattern":
            return self.pattern(t_s)
        return np.asarray(self.protocol.demand(t_s, self.hand_m), dtype=np.float64)

    def run(self, seconds: float, stop: threading.Event | None = None, progress: Any = None) -> int:
        """Publish for ``seconds`` of real time; returns samples pushed."""
        from myocollab.runtime.lsl import local_clock

        outs = make_outlets(self.stream.n_channels, self.fs_hz, prefix=self.prefix)
        limit = int(round(seconds * self.fs_hz))
        t0_wall = time.perf_counter()
        t0_lsl = local_clock()
        sent = 0
        v_robot = np.zeros(3)
        while sent < limit and not (stop is not None and stop.is_set()):
            due = min(limit, int((time.perf_counter() - t0_wall) * self.fs_hz) + 1)
            while due - sent >= self.chunk or (due == limit and due > sent):
                n = min(self.chunk, limit - sent)
                dt = n / self.fs_hz
                out = self.stream.step(self.hand_m, self.demand(sent / self.fs_hz), n)
                if self.follow:
                    v = self._robot_velocity()
                    if v is not None:
                        v_robot = v
                    self.hand_m = np.asarray(out.hand_pos_m, dtype=np.float64) + v_robot * dt
                else:
                    self.hand_m = self.admittance.move(out.hand_pos_m, out.force_measured_n.mean(axis=0), dt)
                t_last = t0_lsl + (sent + n - 1) / self.fs_hz
                _push(outs.emg, np.asarray(out.emg), t_last)
                _push(outs.angles, np.asarray(out.angles_deg), t_last)
                if outs.force is not None:
                    _push(outs.force, np.asarray(out.force_measured_n), t_last)
                sent += n
            if progress is not None:
                progress(sent / self.fs_hz)
            time.sleep(0.002)
        return sent

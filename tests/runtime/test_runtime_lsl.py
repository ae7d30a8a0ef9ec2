"""Real LSL on loopback (LSLAPICFG from conftest): inlets, outlets, lost publishers, a live loop."""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import replace

import numpy as np
import pytest
from runtime_fakes import emg_signal

from myocollab.data.recording import Recording
from myocollab.runtime.config import RuntimeConfig, StreamConfig
from myocollab.runtime.lsl import (
    LSLSource,
    StreamNotFoundError,
    make_outlet,
    open_source,
    pylsl,
    resolve_stream,
)
from myocollab.runtime.publish import publish_recording
from myocollab.runtime.safety import OperatorStop, Stop
from myocollab.runtime.session import open_live_session
from myocollab.runtime.sources import StreamLostError

pytestmark = [pytest.mark.lsl, pytest.mark.timeout(60)]


def _uid() -> str:
    return f"t{uuid.uuid4().hex[:8]}_"


def _pull_until(src: LSLSource, n: int, timeout_s: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    xs, ts = [], []
    deadline = time.monotonic() + timeout_s
    while sum(len(t) for t in ts) < n and time.monotonic() < deadline:
        c = src.pull()
        if c.n:
            xs.append(c.samples)
            ts.append(c.timestamps)
        time.sleep(0.01)
    return np.concatenate(xs) if xs else np.empty((0, src.n_channels)), np.concatenate(ts) if ts else np.empty(0)


def test_inlet_reads_what_an_outlet_pushes() -> None:
    name = _uid() + "emg"
    out = make_outlet(name, "EMG", tuple(f"e{i}" for i in range(6)), "mV", 1000.0)
    src = open_source(name, "", 6, resolve_timeout_s=5.0)
    try:
        x = np.arange(600, dtype=np.float32).reshape(100, 6)
        t0 = pylsl.local_clock()
        out.push_chunk(x, t0)
        got, ts = _pull_until(src, 100)
        np.testing.assert_array_equal(got, x)
        assert np.all(np.diff(ts) > 0) and np.isfinite(src.offset_s) and abs(src.offset_s) < 0.1
    finally:
        src.close()
        del out


def test_resolve_timeout_is_bounded_and_clear() -> None:
    t = time.monotonic()
    with pytest.raises(StreamNotFoundError, match=r"no LSL stream with name '.*nothing' found within 0.3 s"):
        resolve_stream(_uid() + "nothing", timeout_s=0.3)
    assert time.monotonic() - t < 3.0
    with pytest.raises(ValueError, match="name or type"):
        resolve_stream()


def test_channel_count_mismatch_refused_at_open() -> None:
    name = _uid() + "emg"
    out = make_outlet(name, "EMG", ("a", "b", "c"), "mV", 1000.0)
    with pytest.raises(ValueError, match="has 3 channels, the configuration expects 6"):
        open_source(name, "", 6, resolve_timeout_s=5.0)
    del out


def test_lost_publisher_raises() -> None:
    name = _uid() + "emg"
    out = make_outlet(name, "EMG", ("a", "b"), "mV", 1000.0)
    src = open_source(name, "", 2, resolve_timeout_s=5.0)
    out.push_chunk(np.zeros((10, 2), dtype=np.float32))
    _pull_until(src, 10)
    del out
    deadline = time.monotonic() + 10.0
    with pytest.raises(StreamLostError, match="lost"):
        while time.monotonic() < deadline:
            src.pull()
            time.sleep(0.02)
    src.close()


def test_live_loop_over_loopback_then_publisher_dies() -> None:
    prefix = _uid()
    n = 6000
    t = np.arange(n) / 1000.0
    rec = Recording(
        t=t,
        emg=emg_signal(n),
        fs_hz=1000.0,
        angles=np.column_stack([90 + 10 * np.sin(t)] + [np.zeros(n)] * 3),
        force=np.column_stack([5 * np.sin(t), 3 * np.ones(n), np.zeros(n)]),
    )
    stop = threading.Event()
    pub = threading.Thread(target=publish_recording, args=(rec,), kwargs={"seconds": 6.0, "stop": stop, "prefix": prefix})
    pub.start()
    try:
        base = RuntimeConfig()
        lsl = replace(
            base.lsl,
            emg=StreamConfig(prefix + "myocollab_emg", "EMG", 6),
            angles=StreamConfig(prefix + "myocollab_angles", "Angles", 4),
            force_sensor=StreamConfig(prefix + "myocollab_force_sensor", "Force", 3),
            force_outlet=prefix + "force_est",
            velocity_outlet=prefix + "vel",
        )
        cfg = replace(base, lsl=lsl)
        session = open_live_session(cfg, operator=OperatorStop())
        vel_in = pylsl.StreamInlet(resolve_stream(prefix + "vel", timeout_s=5.0), recover=False, as_numpy=True)
        vel_in.open_stream(timeout=5.0)
        stats = session.loop.run(duration_s=1.0)
        assert stats.cycles == 20
        last = session.loop.last
        assert last is not None and last.n_accepted["emg"] > 0
        assert not (last.flags & (Stop.FAULT | Stop.WATCHDOG))
        np.testing.assert_allclose(last.force_n[1], 3.0, atol=1e-5)  # the streamed true force
        vels, _ = vel_in.pull_chunk(timeout=1.0)
        assert np.asarray(vels).shape[1] == 3 and np.asarray(vels).shape[0] >= 10
        # the publisher dies: the loop ends in a latched zero-velocity stop
        stop.set()
        pub.join(timeout=5.0)
        session.loop.run(duration_s=2.0)
        last = session.loop.last
        assert last is not None and last.stopped
        assert last.flags & (Stop.FAULT | Stop.WATCHDOG)
        np.testing.assert_array_equal(last.v_command_m_s, np.zeros(3))
        session.close()
    finally:
        stop.set()
        pub.join(timeout=5.0)

"""Session recording (HDF5, crash-safe) and replay through the same pipeline."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from runtime_fakes import EMAForce, ProportionalController, chunk, emg_signal, tiny_world

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import RuntimeConfig, config_to_json
from myocollab.runtime.factory import Pipeline
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.recorder import SessionRecorder, is_session_file, read_session
from myocollab.runtime.replay import replay_log
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.safety import OperatorStop, Stop
from myocollab.runtime.sources import Chunk, ScriptedSource, StreamLostError

HERE = Path(__file__).resolve().parent


def recorded_world(path: Path, seconds: float = 2.0, n_cycles: int = 30, flush: int = 7, **kw):
    loop, clock, robot = tiny_world(seconds, **kw)
    rec = SessionRecorder(path, {k: s.n_channels for k, s in loop.streams.items()}, config_to_json(RuntimeConfig()), 0.05, flush)
    loop.recorder = rec
    stats = loop.run(n_cycles=n_cycles)
    return loop, stats


def test_session_round_trip(tmp_path: Path) -> None:
    p = tmp_path / "s.h5"
    records = []
    loop, clock, robot = tiny_world(2.0)
    rec = SessionRecorder(p, {"emg": 6, "angles": 4}, config_to_json(RuntimeConfig()), 0.05, 7)
    loop.recorder = rec
    loop.run(n_cycles=30, on_cycle=lambda r: records.append(r))
    assert is_session_file(p)
    s = read_session(p)
    assert s.complete and s.n_cycles == 30 and s.cycle_s == 0.05
    assert s.config == RuntimeConfig().to_dict()
    np.testing.assert_array_equal(s.cycles["force_n"], np.array([r.record.force_n for r in records]))
    np.testing.assert_array_equal(s.cycles["v_command_m_s"], np.array([r.record.v_command_m_s for r in records]))
    np.testing.assert_array_equal(s.cycles["t_stage_s"], np.array([r.record.t_stage_s for r in records]))
    raw = np.concatenate([r.raw["emg"].samples for r in records])
    np.testing.assert_array_equal(s.streams["emg"].samples, raw)
    assert s.streams["emg"].cycle[-1] == 29 and s.cycles["n_received_emg"].sum() == raw.shape[0]
    with pytest.raises(FileExistsError):
        SessionRecorder(p, {"emg": 6}, "{}", 0.05)


def test_session_to_recording(tmp_path: Path) -> None:
    p = tmp_path / "s.h5"
    recorded_world(p, n_cycles=20)
    r = read_session(p).to_recording()
    assert r.n_channels == 6 and r.angles is not None and r.angles.shape[1] == 4
    assert r.n_samples == read_session(p).streams["emg"].samples.shape[0]
    np.testing.assert_allclose(np.diff(r.t), 1e-3)


def test_read_session_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_session(tmp_path / "none.h5")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(ValueError, match="not a readable HDF5"):
        read_session(junk)
    import h5py

    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ValueError, match="not a myocollab runtime session"):
        read_session(other)
    assert not is_session_file(other)


WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    sys.path.insert(0, {here!r})
    from runtime_fakes import tiny_world
    from myocollab.runtime.recorder import SessionRecorder
    loop, clock, robot = tiny_world(1000.0)
    loop.recorder = SessionRecorder({path!r}, {{"emg": 6, "angles": 4}}, "{{}}", 0.05, 5)
    def slow(result):
        time.sleep(0.002)
    loop.run(n_cycles=10**9, on_cycle=slow)
    """
)


def test_killed_writer_leaves_readable_file(tmp_path: Path) -> None:
    p = tmp_path / "crash.h5"
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(here=str(HERE), path=str(p))])
    try:
        deadline = time.monotonic() + 30.0
        n = 0
        while time.monotonic() < deadline:
            if p.exists():
                try:
                    n = read_session(p).n_cycles
                except (OSError, ValueError, KeyError):
                    n = 0
                if n >= 40:
                    break
            time.sleep(0.05)
        assert n >= 40, "writer did not produce cycles in time"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    s = read_session(p)
    assert not s.complete
    assert s.n_cycles >= 40 and s.n_cycles % 5 == 0  # exactly what was flushed
    # the content is the deterministic run: same as a fresh in-process run of that length
    loop, clock, robot = tiny_world(1000.0)
    forces = [loop.step(k * 0.05).record.force_n for k in range(s.n_cycles) if clock.sleep_until(k * 0.05) is None]
    np.testing.assert_array_equal(s.cycles["force_n"], np.array(forces))
    assert s.streams["emg"].cycle.max() < s.n_cycles


def _pipeline() -> Pipeline:
    return Pipeline(EMAForce(), ProportionalController(), lambda f, df: (np.sign(f) + 1).astype(int), {})


def test_replay_reproduces_logged_outputs(tmp_path: Path) -> None:
    p = tmp_path / "s.h5"
    recorded_world(p, seconds=3.0, n_cycles=50, classifier=lambda f, df: (np.sign(f) + 1).astype(int))
    res = replay_log(read_session(p), _pipeline())
    assert res.n_cycles == 50
    assert res.ok(1e-6), res.max_abs_diff
    assert res.max_abs_diff["force_n"] == 0.0


def test_replay_reproduces_faults_overruns_and_operator_stop(tmp_path: Path) -> None:
    x = emg_signal(2000)
    c = [chunk(x[k * 50 : (k + 1) * 50], k * 0.05) for k in range(40)]
    script = c[:5] + [None, None] + c[7:10] + [Chunk(np.full((50, 6), np.nan), c[10].timestamps)] + c[11:15]
    script += [Chunk(c[14].samples, c[14].timestamps)] + c[16:20] + [StreamLostError("gone")] + c[21:24]
    clock = FakeClock()

    class Slow(ProportionalController):
        n = 0

        def act(self, f, df):
            Slow.n += 1
            if Slow.n in (3, 4, 5):
                clock.advance(0.06)
            return super().act(f, df)

    op = OperatorStop()
    loop = OnlineLoop(
        emg=ScriptedSource(script, 6, "emg"), force_source=EMAForce(), controller=Slow(), robot=KinematicRobot(clock),
        clock=clock, cycle_s=0.05, operator=op,
        recorder=SessionRecorder(tmp_path / "f.h5", {"emg": 6}, config_to_json(RuntimeConfig()), 0.05, 4),
    )
    loop.run(n_cycles=len(script) + 2, stop_on_operator=False)
    s = read_session(tmp_path / "f.h5")
    flags = s.cycles["flags"]
    assert np.any(flags & Stop.WATCHDOG) and np.any(flags & Stop.OVERRUN) and np.any(flags & Stop.FAULT)
    res = replay_log(s, Pipeline(EMAForce(), ProportionalController(), None, {}))
    assert res.ok(1e-6), res.max_abs_diff


def test_replay_detects_a_different_pipeline(tmp_path: Path) -> None:
    p = tmp_path / "s.h5"
    recorded_world(p, n_cycles=20)
    res = replay_log(read_session(p), Pipeline(EMAForce(gain_n_per_mv=21.0), ProportionalController(), None, {}))
    assert not res.ok(1e-6) and res.max_abs_diff["force_n"] > 1e-3

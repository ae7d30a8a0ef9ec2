"""Smaller parts: histograms, robots, signal stop, live view, publishers."""

from __future__ import annotations

import os
import signal
import threading
import time
import uuid

import numpy as np
import pytest
from rich.console import Console
from runtime_fakes import tiny_world

from myocollab.runtime.clock import FakeClock, PerfClock
from myocollab.runtime.publish import ForcePattern, ParticipantPublisher
from myocollab.runtime.robot import KinematicRobot, SteppedSimRobot
from myocollab.runtime.safety import OperatorStop
from myocollab.runtime.session import install_signal_stop
from myocollab.runtime.stats import LatencyHistogram
from myocollab.runtime.view import render


def test_histogram_percentiles_close_to_exact() -> None:
    rng = np.random.default_rng(0)
    x = rng.lognormal(np.log(1e-3), 0.5, 5000)
    h = LatencyHistogram()
    for v in x:
        h.add(v)
    for q in (50, 99):
        exact = np.percentile(x, q)
        assert exact <= h.percentile(q) <= exact * 1.06  # upper bin edge, bins ~5 % wide
    assert h.max_s == x.max() and h.n == 5000 and h.mean_s == pytest.approx(x.mean())
    assert np.isnan(LatencyHistogram().percentile(50))


def test_kinematic_robot_integrates_and_stops() -> None:
    clock = FakeClock()
    r = KinematicRobot(clock, position_m=np.array([0.1, 0.0, 0.0]))
    r.send_velocity(np.array([0.01, -0.02, 0.0]))
    clock.advance(0.5)
    np.testing.assert_allclose(r.read_state().position_m, [0.105, -0.01, 0.0])
    r.stop()
    clock.advance(1.0)
    s = r.read_state()
    assert s.stopped and np.all(s.velocity_m_s == 0)
    np.testing.assert_allclose(s.position_m, [0.105, -0.01, 0.0])


class _FakeSim:
    def __init__(self) -> None:
        self.stopped, self.advances, self.enables, self.cmd = False, 0, 0, np.zeros(3)

    def send_velocity(self, v):
        self.cmd = np.zeros(3) if self.stopped else np.asarray(v)

    def advance(self):
        self.advances += 1

    def stop(self):
        self.stopped = True

    def enable(self):
        self.enables += 1
        self.stopped = False

    def read_state(self):
        from myocollab.interfaces import RobotState

        return RobotState(0.0, np.zeros(3), self.cmd, np.zeros(3), self.stopped)


def test_stepped_sim_robot_advances_and_reenables_only_its_own_stops() -> None:
    sim = _FakeSim()
    r = SteppedSimRobot(sim)
    r.send_velocity(np.array([0.01, 0, 0]))
    assert sim.advances == 1
    r.stop()
    r.send_velocity(np.array([0.01, 0, 0]))  # after our stop: re-enabled
    assert sim.enables == 1 and sim.cmd[0] == 0.01
    sim.stopped = True  # the robot stopped itself (its own contact limit)
    r.stop()
    r.send_velocity(np.array([0.01, 0, 0]))
    assert sim.enables == 1 and sim.cmd[0] == 0.0 and sim.advances == 5


def test_signals_press_the_operator_stop() -> None:
    op = OperatorStop()
    restore = install_signal_stop(op)
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        deadline = time.monotonic() + 2.0
        while not op.triggered and time.monotonic() < deadline:
            time.sleep(0.01)
        assert op.triggered and op.reason == "signal SIGTERM"
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
    finally:
        restore()


def test_perf_clock_sleep_until() -> None:
    c = PerfClock()
    t = c.now() + 0.005
    c.sleep_until(t)
    assert c.now() >= t
    c.sleep_until(t - 1.0)  # in the past: returns at once


def test_live_view_renders() -> None:
    loop, clock, robot = tiny_world(1.0)
    loop.run(n_cycles=5)
    console = Console(record=True, width=120)
    console.print(render(loop.last, loop.stats, 0.05))
    text = console.export_text()
    assert "deadline misses" in text and "force N" in text and "v command mm/s" in text
    console.print(render(None, loop.stats, 0.05))


def test_force_pattern_seeded() -> None:
    a = ForcePattern(np.random.default_rng(1))
    b = ForcePattern(np.random.default_rng(1))
    c = ForcePattern(np.random.default_rng(2))
    np.testing.assert_array_equal(a(3.2), b(3.2))
    assert not np.allclose(a(3.2), c(3.2))
    assert np.all(np.abs([a(t) for t in np.linspace(0, 60, 200)]) <= 8.0 + 1e-9)


@pytest.mark.lsl
@pytest.mark.timeout(60)
def test_participant_publisher_streams_into_lsl() -> None:
    from myocollab.runtime.lsl import open_source

    prefix = f"t{uuid.uuid4().hex[:8]}_"
    pub = ParticipantPublisher(seed=0, session_seed=0, prefix=prefix)
    stop = threading.Event()
    th = threading.Thread(target=pub.run, args=(8.0,), kwargs={"stop": stop})
    th.start()
    try:
        emg = open_source(prefix + "myocollab_emg", "", 6, resolve_timeout_s=10.0)
        force = open_source(prefix + "myocollab_force_sensor", "", 3, resolve_timeout_s=10.0)
        deadline = time.monotonic() + 5.0
        got = 0
        while got < 300 and time.monotonic() < deadline:
            c = emg.pull()
            got += c.n
            time.sleep(0.02)
        assert got >= 300
        assert force.pull().samples.shape[1] == 3
        emg.close()
        force.close()
    finally:
        stop.set()
        th.join(timeout=5.0)
    assert not th.is_alive()


def test_histogram_bin_equals_searchsorted() -> None:
    h = LatencyHistogram()
    rng = np.random.default_rng(0)
    e = h.edges_s
    vals = np.concatenate([10 ** rng.uniform(-9, 2, 20000), e, np.nextafter(e, 0), np.nextafter(e, 1),
                           [0.0, -0.0, 11.0, np.inf, np.nan]])
    for v in vals.tolist():
        assert h._bin(v) == int(np.searchsorted(e, v, side="left")), v


def test_perf_clock_for_cycle_spins_short_cycles_and_sleeps_long_ones() -> None:
    import time

    from myocollab.runtime.clock import PerfClock

    assert PerfClock.for_cycle(0.001).spin_s == 0.001  # never sleeps within a 1 ms slot
    assert PerfClock.for_cycle(0.002).spin_s == 0.002
    assert PerfClock.for_cycle(0.05).spin_s == 2e-4  # sleeps, then spins the last 0.2 ms
    c = PerfClock.for_cycle(0.001)
    t = c.now() + 5e-4
    c.sleep_until(t)
    assert time.perf_counter() >= t

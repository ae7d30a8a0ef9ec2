"""The online loop on a fake clock: pipeline, timing, deadline policy and every input fault."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from runtime_fakes import EMAForce, ProportionalController, chunk, emg_signal, tiny_world

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.loop import STAGES, OnlineLoop
from myocollab.runtime.robot import CommandLog, KinematicRobot
from myocollab.runtime.safety import Stop
from myocollab.runtime.sources import Chunk, ScriptedSource, StreamLostError

Z = np.zeros(3)


def scripted_loop(script, n_channels=6, angles_script=None, **kw):
    clock = FakeClock(0.0)
    robot = CommandLog(KinematicRobot(clock, contact_force_fn=kw.pop("contact", None)))
    emg = ScriptedSource(script, n_channels, name="emg")
    angles = ScriptedSource(angles_script, 4, name="angles") if angles_script is not None else None
    loop = OnlineLoop(
        emg=emg,
        angles=angles,
        force_source=kw.pop("force_source", EMAForce()),
        controller=kw.pop("controller", ProportionalController()),
        robot=robot,
        clock=clock,
        cycle_s=0.05,
        **kw,
    )
    return loop, clock, robot


def emg_chunks(n_cycles: int, per_cycle: int = 50, seed: int = 0) -> list[Chunk]:
    x = emg_signal(n_cycles * per_cycle, seed)
    return [chunk(x[k * per_cycle : (k + 1) * per_cycle], k * per_cycle / 1000.0) for k in range(n_cycles)]


def test_loop_runs_pipeline_and_timestamps_every_stage() -> None:
    loop, clock, robot = tiny_world(2.0)
    stats = loop.run(n_cycles=30)
    assert stats.cycles == 30 and stats.deadline_misses == 0
    rec = loop.last
    assert rec is not None and rec.cycle == 29
    assert rec.t_stage_s.shape == (len(STAGES),) and np.all(np.diff(rec.t_stage_s) >= 0)
    assert rec.t_sched_s == pytest.approx(29 * 0.05)
    assert np.all(np.isfinite(rec.force_n)) and np.any(rec.force_n != 0)
    np.testing.assert_allclose(rec.v_command_m_s, np.clip(0.002 * rec.force_n, -0.02, 0.02))
    assert robot.n_stops == 1  # only the final stop of run()
    assert not robot.stopped or robot.n_stops >= 1


def test_dforce_is_difference_per_cycle() -> None:
    loop, clock, _ = tiny_world(1.0)
    recs = []
    for k in range(5):
        clock.sleep_until(k * 0.05)
        recs.append(loop.step(k * 0.05).record)
    np.testing.assert_array_equal(recs[0].dforce_n, Z)
    for a, b in zip(recs[:-1], recs[1:], strict=True):
        np.testing.assert_allclose(b.dforce_n, b.force_n - a.force_n, atol=1e-15)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=120), min_size=1, max_size=25), st.integers(0, 3))
def test_streaming_equals_batch_for_any_chunking(sizes: list[int], seed: int) -> None:
    total = sum(sizes)
    x = emg_signal(max(total, 1), seed)
    script, i = [], 0
    for m in sizes:
        script.append(chunk(x[i : i + m], i / 1000.0) if m else None)
        i += m
    loop, clock, _ = scripted_loop(script, safety=None)
    batch = EMAForce()
    got = []
    for k in range(len(sizes)):
        clock.sleep_until(k * 0.05)
        got.append(loop.step(k * 0.05).record.force_n)
    ref = EMAForce()
    consumed = np.cumsum(sizes)
    for k, c in enumerate(consumed):
        if c == 0:
            np.testing.assert_array_equal(got[k], Z)
            continue
        ref.reset()
        np.testing.assert_allclose(got[k], ref.update(x[:c], None), rtol=0, atol=1e-12)
    del batch


def test_angles_are_held_onto_emg_timestamps() -> None:
    x = emg_signal(100)
    e = [chunk(x[:50], 0.0), chunk(x[50:], 0.05)]
    a = [Chunk(np.array([[500.0, 0, 0, 0]]), np.array([0.0])), Chunk(np.array([[0.0, 0, 0, 0]]), np.array([0.07]))]

    class Spy(EMAForce):
        def update(self, emg, angles):
            self.seen = angles.copy()
            return super().update(emg, angles)

    spy = Spy()
    loop, clock, _ = scripted_loop(e, angles_script=a, force_source=spy)
    loop.step(0.0)
    np.testing.assert_array_equal(spy.seen[:, 0], np.full(50, 500.0))
    clock.sleep_until(0.05)
    loop.step(0.05)
    t = 0.05 + np.arange(50) / 1000.0
    np.testing.assert_array_equal(spy.seen[:, 0], np.where(t >= 0.07, 0.0, 500.0))


def test_emg_waits_for_first_angle_sample() -> None:
    loop, clock, _ = scripted_loop(emg_chunks(2), angles_script=[None, Chunk(np.zeros((1, 4)), np.array([0.06]))])
    r0 = loop.step(0.0).record
    np.testing.assert_array_equal(r0.force_n, Z)
    assert loop.n_waiting_for_angles == 50
    clock.sleep_until(0.05)
    r1 = loop.step(0.05).record
    assert np.any(r1.force_n != 0)


# ---------------------------------------------------------------------------- faults
def _run_script(script, n, caplog, **kw):
    loop, clock, robot = scripted_loop(script, **kw)
    recs = []
    with caplog.at_level(logging.INFO, logger="myocollab.runtime"):
        for k in range(n):
            clock.sleep_until(k * 0.05)
            recs.append(loop.step(k * 0.05).record)
    return recs, robot, loop


def test_fault_stall_stops_by_watchdog(caplog: pytest.LogCaptureFixture) -> None:
    recs, robot, _ = _run_script(emg_chunks(3) + [None, None, None], 6, caplog)
    assert not recs[3].stopped and np.any(recs[3].v_command_m_s != 0)  # one stale cycle tolerated
    for r in recs[4:]:
        assert r.flags & Stop.WATCHDOG
        np.testing.assert_array_equal(r.v_command_m_s, Z)
    assert robot.n_stops >= 1 and "SAFETY STOP (watchdog)" in caplog.text


def test_fault_stall_recovers_when_samples_return(caplog: pytest.LogCaptureFixture) -> None:
    ch = emg_chunks(6)
    recs, _, _ = _run_script(ch[:2] + [None, None] + ch[4:], 6, caplog)
    assert recs[3].stopped and not recs[4].stopped
    assert "WATCHDOG cleared" in caplog.text


def test_fault_burst_is_consumed_whole(caplog: pytest.LogCaptureFixture) -> None:
    x = emg_signal(3000)
    recs, _, _ = _run_script([None, chunk(x, 0.0), None], 3, caplog)
    ref = EMAForce().update(x, None)
    np.testing.assert_allclose(recs[1].force_n, ref, atol=1e-12)
    assert recs[1].n_accepted["emg"] == 3000 and not recs[1].stopped


def test_fault_out_of_order_and_repeated_timestamps(caplog: pytest.LogCaptureFixture) -> None:
    ch = emg_chunks(4)
    repeated = Chunk(ch[1].samples, ch[1].timestamps)  # the same samples again
    shuffled = Chunk(ch[2].samples, ch[2].timestamps[::-1].copy())
    recs, _, loop = _run_script([ch[0], ch[1], repeated, repeated, shuffled], 5, caplog)
    assert recs[2].n_accepted["emg"] == 0 and recs[3].flags & Stop.WATCHDOG
    np.testing.assert_array_equal(recs[3].v_command_m_s, Z)
    assert recs[4].n_accepted["emg"] == 1  # only the newest of the reversed chunk is in order
    assert "repeated or out-of-order timestamps" in caplog.text
    assert loop.guards["emg"].total_out_of_order == 50 + 50 + 49


def test_fault_nan_samples_never_reach_the_estimator(caplog: pytest.LogCaptureFixture) -> None:
    ch = emg_chunks(5)
    bad = [Chunk(np.full_like(c.samples, np.nan), c.timestamps) for c in ch[2:]]
    recs, robot, _ = _run_script(ch[:2] + bad, 5, caplog)
    assert all(np.all(np.isfinite(r.force_n)) for r in recs)
    assert recs[3].flags & Stop.WATCHDOG and recs[4].stopped
    np.testing.assert_array_equal(recs[4].v_command_m_s, Z)
    assert "NaN/inf" in caplog.text


def test_fault_channel_count_change_latches(caplog: pytest.LogCaptureFixture) -> None:
    ch = emg_chunks(4)
    narrow = Chunk(ch[2].samples[:, :5], ch[2].timestamps)
    recs, robot, _ = _run_script([ch[0], ch[1], narrow, ch[3]], 4, caplog)
    assert recs[2].flags & Stop.FAULT and recs[2].input_event["emg"] == 1 and recs[2].bad_width["emg"] == 5
    assert recs[3].stopped  # latched: good data again does not resume
    np.testing.assert_array_equal(recs[3].v_command_m_s, Z)
    assert "changed its channel count: expected 6, got 5" in caplog.text


def test_fault_publisher_dies(caplog: pytest.LogCaptureFixture) -> None:
    ch = emg_chunks(2)
    recs, robot, _ = _run_script([ch[0], ch[1], StreamLostError("gone"), StreamLostError("gone")], 4, caplog)
    assert not recs[1].stopped
    assert recs[2].flags & Stop.FAULT and recs[2].input_event["emg"] == 2
    np.testing.assert_array_equal(recs[3].v_command_m_s, Z)
    assert robot.n_stops >= 1 and "lost its publisher" in caplog.text


def test_fault_estimator_exception_and_nan_output(caplog: pytest.LogCaptureFixture) -> None:
    class Broken(EMAForce):
        def update(self, emg, angles):
            raise RuntimeError("boom")

    recs, _, _ = _run_script(emg_chunks(2), 2, caplog, force_source=Broken())
    assert recs[0].flags & Stop.FAULT and "force estimation failed: RuntimeError: boom" in caplog.text
    np.testing.assert_array_equal(recs[1].v_command_m_s, Z)

    class NaNForce(EMAForce):
        def update(self, emg, angles):
            return np.full(3, np.nan)

    recs, _, _ = _run_script(emg_chunks(2), 2, caplog, force_source=NaNForce())
    assert recs[0].flags & Stop.NONFINITE_FORCE and not recs[0].flags & Stop.FAULT
    np.testing.assert_array_equal(recs[0].v_command_m_s, Z)


def test_controller_nan_is_zeroed(caplog: pytest.LogCaptureFixture) -> None:
    class NaNCtrl(ProportionalController):
        def act(self, f, df):
            return np.array([np.nan, 0.0, 0.0])

    recs, _, _ = _run_script(emg_chunks(2), 2, caplog, controller=NaNCtrl())
    assert recs[0].flags & Stop.NONFINITE_VELOCITY
    np.testing.assert_array_equal(recs[0].v_command_m_s, Z)


def test_contact_force_above_limit_stops(caplog: pytest.LogCaptureFixture) -> None:
    recs, robot, _ = _run_script(emg_chunks(3), 3, caplog, contact=lambda p: np.array([0.0, 0.0, 60.0]))
    assert all(r.flags & Stop.CONTACT and r.stopped for r in recs)
    assert "contact force" in caplog.text


def test_estimated_force_above_limit_stops(caplog: pytest.LogCaptureFixture) -> None:
    recs, robot, _ = _run_script(emg_chunks(3), 3, caplog, force_source=EMAForce(gain_n_per_mv=1e4))
    assert any(r.flags & Stop.FORCE for r in recs) and recs[-1].stopped


# ---------------------------------------------------------------------------- scheduling
def test_deadline_misses_counted_and_policy_stops(caplog: pytest.LogCaptureFixture) -> None:
    clock_box = {}

    class Slow(ProportionalController):
        def __init__(self) -> None:
            super().__init__()
            self.k_call = 0

        def act(self, f, df):
            self.k_call += 1
            if 3 <= self.k_call <= 6:
                clock_box["c"].advance(0.07)  # 70 ms of "computation" in a 50 ms cycle
            return super().act(f, df)

    loop, clock, robot = tiny_world(3.0, controller=Slow())
    clock_box["c"] = clock
    with caplog.at_level(logging.WARNING, logger="myocollab.runtime"):
        stats = loop.run(n_cycles=12)
    assert stats.deadline_misses == 4 and stats.max_late_streak == 4
    assert "missed its deadline" in caplog.text and "SAFETY STOP (deadline)" in caplog.text
    assert stats.flag_counts.get("OVERRUN", 0) >= 2
    # control-stage latency histogram saw the 70 ms
    assert stats.stages["control"].max_s == pytest.approx(0.07)


def test_deadline_miss_of_a_late_start_is_told_apart(caplog: pytest.LogCaptureFixture) -> None:
    """A cycle woken 60 ms after its 50 ms slot misses its deadline with no work of its own: it is
    counted as a late start; an overrun of the cycle's own work is not."""

    class LateWake(FakeClock):
        def sleep_until(self, t_s: float) -> None:
            super().sleep_until(t_s)
            if abs(t_s - 0.15) < 1e-9:  # slot 3
                self.advance(0.06)

    loop, _, _ = tiny_world(3.0, clock=LateWake(0.0))
    with caplog.at_level(logging.WARNING, logger="myocollab.runtime"):
        stats = loop.run(n_cycles=8)
    assert stats.deadline_misses == 1 and stats.late_start_misses == 1
    assert stats.summary()["deadline_misses_late_start"] == 1
    assert "started 60.00 ms after its slot" in caplog.text


def test_overrun_of_own_work_is_not_a_late_start() -> None:
    class Slow(ProportionalController):
        def act(self, f, df):
            if loop.stats.cycles == 2:
                clock.advance(0.06)  # this cycle's own work overruns
            return super().act(f, df)

    loop, clock, robot = tiny_world(3.0, controller=Slow())
    stats = loop.run(n_cycles=8)
    assert stats.deadline_misses == 1 and stats.late_start_misses == 0


def test_late_start_after_the_previous_cycle_overran_past_the_slot() -> None:
    """Cycle 2 (slot 0.10 s) runs 80 ms: it ends at 0.18 s, 30 ms into slot 3, which starts at
    once; its own 30 ms then end at 0.21 s, past its 0.20 s deadline. Both miss; only cycle 3
    started more than half a cycle (25 ms) after its slot."""

    class Slow(ProportionalController):
        def act(self, f, df):
            extra = {2: 0.08, 3: 0.03}.get(loop.stats.cycles, 0.0)
            clock.advance(extra)
            return super().act(f, df)

    loop, clock, robot = tiny_world(3.0, controller=Slow())
    stats = loop.run(n_cycles=8)
    assert stats.deadline_misses == 2 and stats.late_start_misses == 1 and stats.skipped_slots == 0


def test_operator_stop_ends_run_and_stops_robot(caplog: pytest.LogCaptureFixture) -> None:
    loop, clock, robot = tiny_world(3.0)

    def press(result) -> None:
        if result.record.cycle == 4:
            loop.operator.trigger("test button")

    with caplog.at_level(logging.ERROR, logger="myocollab.runtime"):
        stats = loop.run(n_cycles=100, on_cycle=press)
    assert stats.cycles == 6  # the press is seen at the start of cycle 5, which stops and ends the run
    assert loop.last is not None and loop.last.flags & Stop.OPERATOR
    np.testing.assert_array_equal(loop.last.v_command_m_s, Z)
    assert robot.stopped and np.all(robot.velocity_m_s == 0)
    assert "operator stop" in caplog.text


def test_operator_press_during_cycle_wins_before_send() -> None:
    class Pressing(ProportionalController):
        def act(self, f, df):
            loop.operator.trigger("pressed mid-cycle")
            return np.array([0.01, 0, 0])

    loop, clock, robot = tiny_world(1.0, controller=Pressing())
    rec = loop.step(0.0).record
    assert rec.flags & Stop.OPERATOR and rec.operator_stop
    np.testing.assert_array_equal(rec.v_command_m_s, Z)
    assert robot.stopped


def test_robot_stopped_even_when_callback_raises() -> None:
    loop, clock, robot = tiny_world(1.0)

    def boom(result) -> None:
        raise RuntimeError("view crashed")

    with pytest.raises(RuntimeError, match="view crashed"):
        loop.run(n_cycles=5, on_cycle=boom)
    assert robot.stopped


def test_run_validates_arguments() -> None:
    loop, _, _ = tiny_world(1.0)
    with pytest.raises(ValueError, match="n_cycles or duration_s"):
        loop.run()
    with pytest.raises(ValueError, match="duration_s"):
        loop.run(duration_s=0)
    assert loop.run(duration_s=0.5).cycles == 10


def test_run_moves_garbage_collection_into_the_slack_and_restores_it() -> None:
    """realtime_gc (issue 14): during run() the automatic collector is off and the start-up objects
    are frozen; afterwards both are as before. A run without realtime_gc leaves the GC alone."""
    import gc

    seen: list[tuple[bool, int]] = []
    loop, _, _ = tiny_world(1.0)
    was = gc.isenabled()
    gc.enable()
    try:
        loop.run(n_cycles=5, on_cycle=lambda r: seen.append((gc.isenabled(), gc.get_freeze_count())))
        assert all(not on and frozen > 0 for on, frozen in seen)
        assert gc.isenabled() and gc.get_freeze_count() == 0
        seen.clear()
        loop.run(n_cycles=3, on_cycle=lambda r: seen.append((gc.isenabled(), gc.get_freeze_count())), realtime_gc=False)
        assert all(on and frozen == 0 for on, frozen in seen)
    finally:
        if not was:
            gc.disable()


def test_slack_collector_collects_only_what_the_time_left_affords() -> None:
    import gc

    from myocollab.runtime.loop import SlackCollector

    clock = FakeClock(0.0)
    was = gc.isenabled()
    col = SlackCollector(clock, slack_s=(1e-3, 1e-2, 1e-1), force_factor=4)
    col.start()
    try:
        th0 = col.thresholds[0]
        junk = [[i] for i in range(th0 + 10)]  # > threshold live container objects
        assert col.maybe_collect(t_next=0.0) == -1  # no time left: not collected
        assert col.maybe_collect(t_next=0.002) == 0  # 2 ms: generation 0 only
        junk += [[i] for i in range(4 * th0 + 10)]
        assert col.maybe_collect(t_next=0.0) == 0  # far past the threshold: collected regardless
        assert col.collections[0] == 2
        del junk
    finally:
        col.stop()
    assert gc.isenabled() == was and gc.get_freeze_count() == 0

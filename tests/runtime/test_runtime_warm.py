"""Warm stages (``OnlineLoop.run(warm_stages=True)``, ``RuntimeConfig.warm_stages``).

After the last pre-ingest call before a slot the loop runs the classifier kernel, a copy of the
controller and a scratch safety layer on scratch inputs, to bring their code into the caches.
It must change nothing a cycle computes: every recorded field and every command equal the run
without it bit for bit, a stateful controller's own state is not advanced, nothing is logged,
and a failing warm-up switches itself off without touching the run.
"""

from __future__ import annotations

import logging
import threading

import numpy as np
import pytest
from runtime_fakes import EMAForce, emg_signal

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ControllerConfig, RuntimeConfig, config_from_dict
from myocollab.runtime.factory import build_controller
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.robot import CommandLog, KinematicRobot
from myocollab.runtime.sources import ArraySource

FIELDS = ("force_n", "dforce_n", "v_request_m_s", "v_command_m_s", "submotion", "t_stage_s", "robot_position_m")


class CountingController:
    """A controller with state: v = k * F * (number of calls so far), so any extra call to the
    loop's own controller would change every later command."""

    def __init__(self, k: float = 1e-4) -> None:
        self.k = k
        self.calls = 0
        self.copy_raises = False

    def reset(self) -> None:
        self.calls = 0

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        if self.copy_raises and getattr(self, "is_copy", False):
            raise RuntimeError("the copy fails")
        self.calls += 1
        return self.k * self.calls * np.asarray(force_n, dtype=np.float64)

    def __deepcopy__(self, memo: dict) -> CountingController:
        other = CountingController(self.k)
        other.calls, other.copy_raises = self.calls, self.copy_raises
        other.is_copy = True  # type: ignore[attr-defined]
        return other


class UncopyableController(CountingController):
    """Holds a lock: ``copy.deepcopy`` fails (as for a controller holding a device handle)."""

    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()

    def __deepcopy__(self, memo: dict) -> CountingController:
        raise TypeError("cannot pickle '_thread.lock' object")


def _world(controller, *, adc: bool = False, seconds: float = 1.2, nan_rows: bool = True, scale: float = 20.0):  # type: ignore[no-untyped-def]
    """EMG x ``scale`` (20: the estimate passes 50 N after a few cycles and the stop latches; 10: it stays below)."""
    clock = FakeClock(0.0)
    n = int(seconds * 1000) + 1
    x = emg_signal(n, 3) * scale
    if nan_rows:
        x[[120, 480, 777], 2] = np.nan  # dropped by the guard
    ang = np.column_stack([90 + 10 * np.sin(np.arange(n) / 500.0)] + [np.full(n, 5.0)] * 3)
    adc_ctrl, classifier = build_controller(ControllerConfig(), 0.05, 0.02)
    robot = CommandLog(KinematicRobot(clock))
    loop = OnlineLoop(emg=ArraySource(x, 1000.0, clock, name="emg"), angles=ArraySource(ang, 1000.0, clock, name="angles"),
                      force_source=EMAForce(), controller=adc_ctrl if adc else controller, robot=robot, clock=clock,
                      cycle_s=0.05, classifier=classifier)
    return loop, robot


def _run(loop: OnlineLoop, warm: bool, n: int = 20, ingest_s: float | None = 0.005, lead_s: float = 0.0005) -> list:
    out: list = []
    loop.run(n_cycles=n, ingest_s=ingest_s, ingest_lead_s=lead_s, on_cycle=out.append, realtime_gc=False,
             warm_stages=warm)
    return out


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b) > 0
    for ra, rb in zip(a, b, strict=True):
        x, y = ra.record, rb.record
        for name in FIELDS:
            assert getattr(x, name).tobytes() == getattr(y, name).tobytes(), f"cycle {x.cycle}: {name}"
        assert (x.flags, x.n_received, x.n_accepted, x.input_event, x.bad_width) == (
            y.flags, y.n_received, y.n_accepted, y.input_event, y.bad_width)
        for key in ra.raw:
            assert ra.raw[key].samples.tobytes() == rb.raw[key].samples.tobytes()
            assert ra.raw[key].timestamps.tobytes() == rb.raw[key].timestamps.tobytes()


@pytest.mark.parametrize(("adc", "scale"), [(True, 20.0), (False, 20.0), (True, 10.0)])
def test_warm_stages_change_no_output_and_not_the_controllers_state(adc: bool, scale: float) -> None:
    results, commands, calls, warm_n = {}, {}, {}, {}
    for warm in (False, True):
        ctrl = CountingController()
        loop, robot = _world(ctrl, adc=adc, scale=scale)
        results[warm] = _run(loop, warm)
        commands[warm] = [c.tobytes() for c in robot.commands]
        calls[warm] = ctrl.calls
        warm_n[warm] = loop.stats.warm_work.n
    _assert_same(results[False], results[True])
    assert commands[False] == commands[True] and len(commands[True]) > 0
    assert calls[False] == calls[True]  # the loop's controller was called once per cycle either way
    assert warm_n == {False: 0, True: 19}  # one warm-up before each slot but the first (no wait before it), timed
    if not adc:
        assert calls[True] == 20
    stopped = [r.record.stopped for r in results[True]]
    assert any(stopped) == (scale == 20.0)  # the 50 N stop latches in the same cycle with and without


def test_warm_stages_log_nothing_and_leave_the_safety_state(caplog: pytest.LogCaptureFixture) -> None:
    loop, _ = _world(CountingController(), adc=True, nan_rows=False, scale=10.0)
    with caplog.at_level(logging.DEBUG, logger="myocollab.runtime"):
        _run(loop, True)
    assert [r.getMessage() for r in caplog.records if r.levelno >= logging.INFO] == []
    assert loop.safety.latched == 0 and loop.safety.latch_message == ""


def test_warm_stages_need_pre_ingest() -> None:
    loop, _ = _world(CountingController())
    _run(loop, True, ingest_s=None)
    assert loop.stats.warm_work.n == 0


def test_an_uncopyable_controller_is_not_warmed_and_the_run_is_the_same(caplog: pytest.LogCaptureFixture) -> None:
    out = {}
    for warm in (False, True):
        loop, _ = _world(UncopyableController())
        with caplog.at_level(logging.INFO, logger="myocollab.runtime"):
            out[warm] = _run(loop, warm)
    _assert_same(out[False], out[True])
    assert any("cannot be copied" in r.getMessage() for r in caplog.records)


def test_a_failing_warm_up_switches_itself_off(caplog: pytest.LogCaptureFixture) -> None:
    out = {}
    for warm in (False, True):
        ctrl = CountingController()
        ctrl.copy_raises = True
        loop, _ = _world(ctrl)
        with caplog.at_level(logging.WARNING, logger="myocollab.runtime"):
            out[warm] = _run(loop, warm)
        if warm:
            assert loop.stats.warm_work.n == 19  # still called and timed; after the failure each returns at once
    _assert_same(out[False], out[True])
    assert sum("warm stages switched off: RuntimeError: the copy fails" in r.getMessage() for r in caplog.records) == 1
    assert out[True][-1].record.flags == out[False][-1].record.flags


def test_warm_stages_config() -> None:
    assert RuntimeConfig().warm_stages is True
    assert config_from_dict({"warm_stages": False}).warm_stages is False
    with pytest.raises(ValueError, match=r"config: RuntimeConfig.warm_stages must be true or false, got 'yes'"):
        config_from_dict({"warm_stages": "yes"})


class SlowCopyController(CountingController):
    """Its copy's ``act`` takes ``slow_s`` of the (shared) fake clock: a warm-up that runs long."""

    def __init__(self, clock: FakeClock, slow_s: float) -> None:
        super().__init__()
        self.clock, self.slow_s = clock, slow_s

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        if getattr(self, "is_copy", False):
            self.clock.advance(self.slow_s)
        return super().act(force_n, dforce_n)

    def __deepcopy__(self, memo: dict) -> CountingController:
        other = SlowCopyController(self.clock, self.slow_s)
        other.calls = self.calls
        other.is_copy = True  # type: ignore[attr-defined]
        return other


def test_a_warm_up_longer_than_the_time_left_is_skipped_and_does_not_delay_the_slot() -> None:
    out, stats = {}, {}
    for warm in (False, True):
        loop, _ = _world(CountingController())
        loop.controller = SlowCopyController(loop.clock, 0.002)  # type: ignore[arg-type, assignment]  # 2 ms > lead 0.5 ms
        if not warm:  # the warmer's two timed warm-ups when it is made (before the first slot) took 4 ms
            loop.clock.advance(0.004)
        out[warm] = _run(loop, warm)
        stats[warm] = loop.stats
    _assert_same(out[False], out[True])  # t_stage_s included: no cycle started late
    assert all(r.record.t_stage_s[0] == r.record.t_sched_s for r in out[True])
    assert (stats[True].warm_work.n, stats[True].warm_skipped) == (0, 19)
    # with 5 ms left (no lead call) the same warm-up fits and runs before every slot but the first
    loop, _ = _world(CountingController())
    loop.controller = SlowCopyController(loop.clock, 0.002)  # type: ignore[arg-type, assignment]
    _run(loop, True, lead_s=0.0)
    assert (loop.stats.warm_work.n, loop.stats.warm_skipped) == (19, 0)
    assert loop.stats.summary()["warm_skipped"] == 0


class MutatingController(CountingController):
    """Writes into the arrays it is given (a misbehaving controller): the warm-up's must be scratch."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        v = super().act(force_n, dforce_n)
        force_n *= 3.0
        dforce_n += 1.0
        return v

    def __deepcopy__(self, memo: dict) -> CountingController:
        other = MutatingController(self.k)
        other.calls = self.calls
        return other


class OwnRandomController(CountingController):
    """Draws from its own generator in ``act``: the copy draws from a copy of it."""

    def __init__(self) -> None:
        super().__init__()
        self.rng = np.random.default_rng(7)

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        return 1e-4 * np.asarray(force_n, dtype=np.float64) * self.rng.uniform(0.5, 1.5, 3)

    __deepcopy__ = None  # type: ignore[assignment]  # the default deep copy (the generator is copied)


@pytest.mark.parametrize("make", [MutatingController, OwnRandomController])
def test_warm_stages_do_not_leak_through_inputs_or_a_random_state(make) -> None:  # type: ignore[no-untyped-def]
    out = {}
    for warm in (False, True):
        loop, _ = _world(make(), scale=10.0)
        out[warm] = _run(loop, warm)
        assert loop.stats.warm_work.n == (19 if warm else 0)
    _assert_same(out[False], out[True])


def test_a_warm_session_replays_exactly_through_a_50n_stop_and_an_interrupt(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from myocollab.control.fuzzy import FuzzySubMotionClassifier
    from myocollab.runtime.config import config_to_json
    from myocollab.runtime.factory import Pipeline
    from myocollab.runtime.recorder import SessionRecorder, read_session
    from myocollab.runtime.replay import replay_log
    from myocollab.runtime.safety import Stop

    cfg = ControllerConfig()
    for scale, interrupt_at in ((20.0, None), (10.0, 13)):
        p = tmp_path / f"s{scale:g}.h5"
        loop, robot = _world(None, adc=True, scale=scale)
        loop.recorder = SessionRecorder(p, {"emg": 6, "angles": 4}, config_to_json(RuntimeConfig()), 0.05, 5)
        if interrupt_at is not None:  # Ctrl-C right after a command is sent, before the cycle's log merge
            send = robot.send_velocity
            sent: list[np.ndarray] = []

            def send_then_interrupt(v: np.ndarray, send=send, sent=sent, at: int = interrupt_at) -> None:  # type: ignore[no-untyped-def]
                send(v)
                sent.append(v)
                if len(sent) == at:
                    raise KeyboardInterrupt

            robot.send_velocity = send_then_interrupt  # type: ignore[method-assign]
            with pytest.raises(KeyboardInterrupt):
                _run(loop, True, n=20)
        else:
            _run(loop, True, n=20)
        log_ = read_session(p)  # complete (closed by run's finally) and readable
        assert log_.n_cycles == (20 if interrupt_at is None else interrupt_at - 1)
        if interrupt_at is None:
            assert np.any(log_.cycles["flags"].astype(int) & int(Stop.FORCE))
        ctrl, _ = build_controller(cfg, 0.05, 0.02)
        res = replay_log(log_, Pipeline(EMAForce(), ctrl, FuzzySubMotionClassifier(cfg.force_max_n, cfg.dforce_max_n).classify, {}))
        assert res.n_cycles == log_.n_cycles
        assert res.ok(0.0), res.max_abs_diff


class NaNAtCalls(EMAForce):
    """The EMA force, but NaN on given calls (a model gone non-finite for a moment)."""

    def __init__(self, nan_calls: set[int]) -> None:
        super().__init__()
        self.nan_calls = nan_calls

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        f = super().update(emg, angles)
        return np.full(3, np.nan) if self.n_calls in self.nan_calls else f


@pytest.mark.parametrize("case", ["stale", "nan"])
def test_warm_stages_keep_the_stale_input_and_non_finite_stops(case: str) -> None:
    from myocollab.runtime.safety import Stop

    out = {}
    for warm in (False, True):
        # stale: the EMG ends at 0.6 s (no fresh sample afterwards); nan: the force is NaN on calls 40-69 (cycles ~4-6)
        loop, robot = _world(None, adc=True, scale=10.0, nan_rows=False, seconds=0.6 if case == "stale" else 1.2)
        if case == "nan":
            loop.force_source = NaNAtCalls(set(range(40, 70)))  # type: ignore[assignment]
        out[warm] = _run(loop, warm)
        assert all(np.all(np.isfinite(c)) and np.all(np.abs(c) <= 0.02) for c in robot.commands)
    _assert_same(out[False], out[True])
    flags = [r.record.flags for r in out[True]]
    bit = Stop.WATCHDOG if case == "stale" else Stop.NONFINITE_FORCE
    assert any(f & int(bit) for f in flags)
    assert all(not r.record.v_command_m_s.any() for r in out[True] if r.record.flags & int(bit))


class FileLoggingController(CountingController):
    """Writes one line per ``act`` to an open file (a real handle: ``copy.deepcopy`` refuses it)."""

    def __init__(self, fh) -> None:  # type: ignore[no-untyped-def]
        super().__init__()
        self.fh = fh

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        self.fh.write(f"{force_n[0]!r}\n")
        return super().act(force_n, dforce_n)

    __deepcopy__ = None  # type: ignore[assignment]  # the default deep copy


class TorchController(CountingController):
    """``act`` through a small torch module (deep-copied with its parameters)."""

    def __init__(self) -> None:
        import torch

        super().__init__()
        torch.manual_seed(0)
        self.net = torch.nn.Linear(3, 3, dtype=torch.float64)

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            return 1e-4 * self.net(torch.from_numpy(np.ascontiguousarray(force_n))).numpy()

    __deepcopy__ = None  # type: ignore[assignment]


def test_controllers_with_a_file_handle_or_a_torch_module(tmp_path, caplog: pytest.LogCaptureFixture) -> None:  # type: ignore[no-untyped-def]
    out, text = {}, {}
    for warm in (False, True):
        p = tmp_path / f"log{warm}.txt"
        with open(p, "w") as fh, caplog.at_level(logging.INFO, logger="myocollab.runtime"):
            loop, _ = _world(FileLoggingController(fh), scale=10.0)
            out[warm] = _run(loop, warm)
        text[warm] = p.read_text()
    _assert_same(out[False], out[True])
    assert text[False] == text[True] and text[True].count("\n") == 20  # the loop's 20 calls only
    assert any("cannot be copied" in r.getMessage() for r in caplog.records)
    for warm in (False, True):
        loop, _ = _world(TorchController(), scale=10.0)
        out[warm] = _run(loop, warm)
        assert loop.stats.warm_work.n == (19 if warm else 0)
    _assert_same(out[False], out[True])
    assert np.any(np.array([r.record.v_request_m_s for r in out[True]]))

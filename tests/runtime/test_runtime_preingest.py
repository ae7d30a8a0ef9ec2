"""Pre-ingest (``OnlineLoop.run(ingest_s=...)``): the same outputs as one pull per cycle, and replay.

Between two slots the loop pulls and consumes what has arrived every ``ingest_s``; the slot's
cycle then handles only its last samples. Everything a cycle records (force, Delta F, request,
command, flags, counts, input events) must equal the one-pull-per-cycle run bit for bit, for any
ingest interval, angle rate and angle delay, and a pre-ingested recording must replay exactly
with one pull per cycle.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from runtime_fakes import EMAForce, ProportionalController, emg_signal

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import RuntimeConfig, config_to_json
from myocollab.runtime.factory import Pipeline
from myocollab.runtime.loop import EVENT_LOST, OnlineLoop
from myocollab.runtime.recorder import SessionRecorder, read_session
from myocollab.runtime.replay import replay_log
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.safety import Stop
from myocollab.runtime.sources import ArraySource, Chunk

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "force"))
from force_testdata import TINY, small_feature_config, synthetic_recording  # noqa: E402

FIELDS = ("force_n", "dforce_n", "v_request_m_s", "v_command_m_s", "submotion")


def _world(force_source, *, seconds: float = 1.5, angle_fs: float = 1000.0, angle_delay_s: float = 0.0,
           cycle_s: float = 0.05, emg=None, recorder=None, n_angles: int = 4) -> OnlineLoop:
    clock = FakeClock(0.0)
    n = int(seconds * 1000) + 1
    x = emg_signal(n, 3) if emg is None else emg
    src = ArraySource(x, 1000.0, clock, name="emg")
    m = int(seconds * angle_fs) + 1
    ang = np.column_stack([90 + 10 * np.sin(np.arange(m) / (0.5 * angle_fs))] + [np.full(m, 5.0)] * (n_angles - 1))
    angles = ArraySource(ang, angle_fs, clock, t0_s=angle_delay_s, name="angles")
    return OnlineLoop(emg=src, angles=angles, force_source=force_source, controller=ProportionalController(),
                      robot=KinematicRobot(clock), clock=clock, cycle_s=cycle_s,
                      classifier=lambda f, df: (np.sign(f) + 1).astype(np.int64), recorder=recorder)


def _records(loop: OnlineLoop, n_cycles: int, ingest_s: float | None, lead_s: float = 0.0) -> list:
    out: list = []
    loop.run(n_cycles=n_cycles, ingest_s=ingest_s, ingest_lead_s=lead_s, on_cycle=lambda r: out.append(r),
             realtime_gc=False)
    return out


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        x, y = ra.record, rb.record
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=f"cycle {x.cycle}: {name}")
        assert (x.flags, x.n_received, x.n_accepted, x.input_event) == (y.flags, y.n_received, y.n_accepted, y.input_event)
        for key in ra.raw:
            np.testing.assert_array_equal(ra.raw[key].samples, rb.raw[key].samples)
            np.testing.assert_array_equal(ra.raw[key].timestamps, rb.raw[key].timestamps)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    ingest_ms=st.sampled_from([1.0, 2.0, 3.0, 7.0, 25.0]),
    lead_frac=st.sampled_from([0.0, 0.25, 0.9]),
    angle_fs=st.sampled_from([1000.0, 100.0, 37.0]),
    delay_ms=st.sampled_from([0.0, 4.0, 60.0]),
)
def test_pre_ingest_gives_the_outputs_of_one_pull_per_cycle(ingest_ms: float, lead_frac: float, angle_fs: float,
                                                            delay_ms: float) -> None:
    """Angles slower than EMG, or starting late (EMG then waits for them), exercise the rule
    that EMG rows are consumed early only when their held angle is final."""
    kw = dict(angle_fs=angle_fs, angle_delay_s=delay_ms / 1000.0)
    whole = _records(_world(EMAForce(), **kw), 25, None)
    pre_loop = _world(EMAForce(), **kw)
    pre = _records(pre_loop, 25, ingest_ms / 1000.0, lead_frac * ingest_ms / 1000.0)
    _assert_same(pre, whole)
    assert pre_loop.stats.ingest_work.n > 0
    if delay_ms:
        assert pre_loop.n_waiting_for_angles > 0  # the early EMG really waited for the angles


def _aga_tgnn():
    from myocollab.force.registry import make_estimator
    from myocollab.force.streaming import StreamingForceEstimator

    est = make_estimator("aga-tgnn", feature_config=small_feature_config(), **TINY)
    est.fit([synthetic_recording(6, 0, n_angles=4)])
    return est, StreamingForceEstimator


def test_pre_ingest_with_the_aga_tgnn_estimator_is_bit_identical() -> None:
    est, streaming = _aga_tgnn()
    rec = synthetic_recording(1.6, 5, n_angles=4)
    whole = _records(_world(streaming(est), emg=rec.emg), 30, None)
    pre = _records(_world(streaming(est), emg=rec.emg), 30, 0.005, 0.0005)  # the RuntimeConfig defaults
    _assert_same(pre, whole)
    assert np.any(np.abs(np.array([r.record.force_n for r in pre])) > 0)  # the model really ran


def test_pre_ingested_session_replays_exactly_with_one_pull_per_cycle(tmp_path: Path) -> None:
    p = tmp_path / "s.h5"
    rec = SessionRecorder(p, {"emg": 6, "angles": 4}, config_to_json(RuntimeConfig()), 0.05, 5)
    loop = _world(EMAForce(), recorder=rec, angle_fs=100.0)
    loop.run(n_cycles=25, ingest_s=0.003, realtime_gc=False)
    res = replay_log(read_session(p), Pipeline(EMAForce(), ProportionalController(),
                                               lambda f, df: (np.sign(f) + 1).astype(np.int64), {}))
    assert res.n_cycles == 25
    assert res.ok(0.0), res.max_abs_diff


class _LosesItMidCycle(ArraySource):
    """An EMG source whose publisher disappears at a given time (inside a cycle)."""

    def __init__(self, *args, lost_at_s: float, **kw) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kw)
        self.lost_at_s = lost_at_s

    def pull(self) -> Chunk:
        from myocollab.runtime.sources import StreamLostError

        if self.clock.now() >= self.lost_at_s:
            raise StreamLostError("publisher gone")
        return super().pull()


def test_stream_lost_between_cycles_keeps_the_previous_force_and_replays(tmp_path: Path) -> None:
    clock = FakeClock(0.0)
    x = emg_signal(2001, 4)
    p = tmp_path / "lost.h5"
    rec = SessionRecorder(p, {"emg": 6}, config_to_json(RuntimeConfig()), 0.05, 5)
    loop = OnlineLoop(emg=_LosesItMidCycle(x, 1000.0, clock, name="emg", lost_at_s=0.523), force_source=EMAForce(),
                      controller=ProportionalController(), robot=KinematicRobot(clock), clock=clock, cycle_s=0.05,
                      recorder=rec)
    out: list = []
    loop.run(n_cycles=16, ingest_s=0.005, on_cycle=lambda r: out.append(r), realtime_gc=False, stop_on_operator=False)
    k = next(i for i, r in enumerate(out) if r.record.input_event["emg"] == EVENT_LOST)
    assert k == 11  # the slot at 0.55 s: the loss happened in its pre-ingest, at 0.523 s
    assert out[k].record.flags & Stop.FAULT
    np.testing.assert_array_equal(out[k].record.force_n, out[k - 1].record.force_n)  # as one pull per cycle
    assert out[k].raw["emg"].samples.shape[0] > 0  # what arrived before the loss is logged
    res = replay_log(read_session(p), Pipeline(EMAForce(), ProportionalController(), None, {}))
    assert res.ok(0.0), res.max_abs_diff


class _FailsOnSmallChunks(EMAForce):
    def update(self, emg, angles):  # type: ignore[no-untyped-def]
        if self.n_calls >= 3:
            raise RuntimeError("model broke")
        return super().update(emg, angles)


def test_estimator_failure_during_pre_ingest_latches_a_fault_with_nan_force() -> None:
    loop = _world(_FailsOnSmallChunks())
    out = _records(loop, 5, 0.01)
    bad = [r.record for r in out if r.record.flags & Stop.FAULT]
    assert bad, "the failure must latch a fault"
    assert np.all(np.isnan(bad[0].force_n))
    assert not np.any(bad[0].v_command_m_s)


@pytest.mark.parametrize("ingest_s", [-0.001, 0.026, 1.0])
def test_ingest_interval_is_validated(ingest_s: float) -> None:
    loop = _world(EMAForce())
    with pytest.raises(ValueError, match="ingest_s must be 0 .off. or in"):
        loop.run(n_cycles=1, ingest_s=ingest_s)


def test_zero_or_none_ingest_is_one_pull_per_cycle() -> None:
    loop = _world(EMAForce())
    loop.run(n_cycles=4, ingest_s=0.0, realtime_gc=False)
    assert loop.stats.ingest_work.n == 0


def test_pre_ingest_runs_on_its_grid_and_once_before_the_slot() -> None:
    loop = _world(EMAForce())
    times: list[float] = []
    real = loop.ingest

    def spy() -> None:
        times.append(loop.clock.now())
        real()

    loop.ingest = spy  # type: ignore[method-assign]
    loop.run(n_cycles=3, ingest_s=0.01, ingest_lead_s=0.002, realtime_gc=False)
    # slots at 0, 0.05, 0.10: before slot 0.05 the grid 0.01..0.04 and the lead call at 0.048, same before 0.10
    want = [0.01, 0.02, 0.03, 0.04, 0.048, 0.06, 0.07, 0.08, 0.09, 0.098]
    np.testing.assert_allclose(times, want, atol=1e-12)
    assert loop.stats.ingest_work.n == len(want)


def test_runtime_config_ingest_settings() -> None:
    assert RuntimeConfig().pre_ingest_s == 0.005 and RuntimeConfig().ingest_lead_s == 0.0005
    assert RuntimeConfig(cycle_s=0.001).pre_ingest_s == 0.0  # 1 ms cycles pull once per cycle
    assert RuntimeConfig(ingest_s=0.0).pre_ingest_s == 0.0
    with pytest.raises(ValueError, match="ingest_s must be in"):
        RuntimeConfig(ingest_s=-0.001)
    with pytest.raises(ValueError, match="ingest_lead_s must be in"):
        RuntimeConfig(ingest_s=0.005, ingest_lead_s=0.005)


def test_ingest_lead_is_validated() -> None:
    loop = _world(EMAForce())
    with pytest.raises(ValueError, match="ingest_lead_s must be in"):
        loop.run(n_cycles=1, ingest_s=0.005, ingest_lead_s=0.006)

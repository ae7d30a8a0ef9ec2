"""Input guard, paced array source, sample-and-hold alignment and the runtime configuration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import RuntimeConfig, config_from_dict, load_config
from myocollab.runtime.sources import (
    ArraySource,
    ChannelCountError,
    Chunk,
    GuardResult,
    InputGuard,
    SampleHold,
)

REPO = Path(__file__).resolve().parents[2]


def test_guard_drops_repeated_and_out_of_order_timestamps() -> None:
    g = InputGuard("emg", 2)
    r = g.check(Chunk(np.ones((4, 2)), np.array([1.0, 2.0, 2.0, 1.5])))
    np.testing.assert_array_equal(r.timestamps, [1.0, 2.0])
    assert r.n_out_of_order == 2 and r.n_received == 4
    r = g.check(Chunk(np.ones((3, 2)), np.array([0.5, 2.0, 3.0])))  # older than the newest seen
    np.testing.assert_array_equal(r.timestamps, [3.0])
    assert g.total_out_of_order == 4


def test_guard_drops_nonfinite_rows() -> None:
    g = InputGuard("emg", 2)
    x = np.array([[1.0, 2.0], [np.nan, 0.0], [3.0, np.inf], [4.0, 5.0]])
    r = g.check(Chunk(x, np.arange(4.0)))
    np.testing.assert_array_equal(r.samples, [[1.0, 2.0], [4.0, 5.0]])
    assert r.n_nonfinite == 2 and r.fresh


def test_guard_refuses_channel_count_change() -> None:
    g = InputGuard("emg", 6)
    with pytest.raises(ChannelCountError, match="expected 6, got 5"):
        g.check(Chunk(np.zeros((3, 5)), np.arange(3.0)))
    with pytest.raises(ChannelCountError, match="timestamps"):
        g.check(Chunk(np.zeros((3, 6)), np.arange(2.0)))


def test_array_source_delivers_what_is_due() -> None:
    clock = FakeClock(0.0)
    src = ArraySource(np.arange(20.0)[:, None], 100.0, clock)
    assert src.pull().n == 1  # sample 0 at t=0
    clock.advance(0.05)
    c = src.pull()
    np.testing.assert_array_equal(c.samples[:, 0], [1, 2, 3, 4, 5])
    np.testing.assert_allclose(c.timestamps, [0.01, 0.02, 0.03, 0.04, 0.05])
    assert src.pull().n == 0
    clock.advance(10.0)
    assert src.pull().n == 14  # then exhausted
    assert src.pull().n == 0


def test_sample_hold_uses_newest_sample_not_after_each_time() -> None:
    h = SampleHold(1)
    h.push(GuardResult(np.array([[10.0], [20.0]]), np.array([0.0, 1.0]), 2, 0, 0))
    np.testing.assert_array_equal(h.align(np.array([-1.0, 0.0, 0.5, 1.0, 7.0]))[:, 0], [10, 10, 10, 20, 20])
    h.push(GuardResult(np.array([[30.0]]), np.array([2.0]), 1, 0, 0))
    np.testing.assert_array_equal(h.align(np.array([1.5, 2.5]))[:, 0], [20, 30])


def test_default_toml_equals_dataclass_defaults() -> None:
    assert load_config(REPO / "configs" / "runtime_default.toml").to_dict() == RuntimeConfig().to_dict()


def test_json_config_round_trip(tmp_path: Path) -> None:
    cfg = RuntimeConfig(cycle_s=0.001)
    p = tmp_path / "c.json"
    p.write_text(json.dumps(cfg.to_dict()))
    assert load_config(p).to_dict() == cfg.to_dict()


def test_config_unknown_key_names_path() -> None:
    with pytest.raises(ValueError, match=r"config\.safety: unknown key\(s\) \['vmax'\]"):
        config_from_dict({"safety": {"vmax": 1}})


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"cycle_s": 0.0005}, "cycle_s"),
        ({"emg_fs_hz": 0}, "emg_fs_hz"),
        ({"force": {"kind": "model"}}, "model_path"),
        ({"force": {"kind": "oracle"}}, "ForceConfig.kind"),
        ({"controller": {"kind": "actor_critic"}}, "ControllerConfig.path"),
        ({"controller": {"kind": "pid"}}, "ControllerConfig.kind"),
        ({"controller": {"adc_f_min_n": 20.0}}, "adc_f_min_n"),
        ({"lsl": {"resolve_timeout_s": 0}}, "resolve_timeout_s"),
        ({"lsl": {"emg": {"n_channels": 0}}}, "n_channels"),
        ({"record": {"flush_every_cycles": 0}}, "flush_every_cycles"),
        ({"robot": {"kind": "ur5"}}, "RobotConfig.kind"),
        ({"view_every_cycles": 0}, "view_every_cycles"),
    ],
)
def test_config_validation_names_field(data: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        config_from_dict(data)


def test_load_config_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not found"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("cycle_s = = 1")
    with pytest.raises(ValueError, match=r"bad\.toml: cannot parse"):
        load_config(bad)


def test_classifier_can_be_switched_off() -> None:
    from myocollab.runtime.factory import build_pipeline

    assert build_pipeline(RuntimeConfig()).classifier is not None
    off = config_from_dict({"controller": {"classify_submotion": False}})
    assert build_pipeline(off).classifier is None


def test_sample_hold_memory_is_bounded_without_align() -> None:
    h = SampleHold(2, max_keep=100)
    for k in range(50):
        h.push(GuardResult(np.zeros((10, 2)), k * 10 + np.arange(10.0), 10, 0, 0))
    assert h._t.shape[0] == 100 and h._x.shape == (100, 2)
    np.testing.assert_array_equal(h.align(np.array([499.0]))[:, 0], [0.0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 5), min_size=1, max_size=12), st.integers(0, 2**31 - 1))
def test_sample_hold_fast_path_equals_the_general_rule(sizes: list[int], seed: int) -> None:
    """Interleaved angle and EMG chunks (EMG times increasing, as the guard ensures, sometimes before
    and sometimes after the newest angle): align == newest sample not after t, else the oldest."""
    rng = np.random.default_rng(seed)
    h = SampleHold(2)
    all_t: list[float] = []
    all_x: list[np.ndarray] = []
    t, t_emg = 0.0, -np.inf
    for m in sizes:
        ta = t + np.cumsum(rng.integers(1, 3, m)).astype(float)
        xa = rng.normal(size=(m, 2))
        h.push(GuardResult(xa, ta, m, 0, 0))
        all_t += ta.tolist()
        all_x += list(xa)
        t = float(ta[-1])
        te = np.unique(t + rng.integers(-4, 3, int(rng.integers(1, 4))).astype(float))
        te = te[te > t_emg]
        if te.size == 0:
            continue
        t_emg = float(te[-1])
        got = h.align(te)
        tt = np.array(all_t)
        for i, ti in enumerate(te):
            j = max(int(np.searchsorted(tt, ti, side="right")) - 1, 0)
            np.testing.assert_array_equal(got[i], all_x[j])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 0.02), min_size=1, max_size=30), st.booleans())
def test_array_source_rows_equal_the_modular_rule(steps: list[float], loop: bool) -> None:
    """Rows delivered (views or gathers) are samples[i % n] for the due indices i, in order."""
    clock = FakeClock()
    x = np.arange(37 * 2, dtype=float).reshape(37, 2)
    src = ArraySource(x, 1000.0, clock, 0.0, loop=loop)
    src.t0_s = 0.3  # a start off the sample grid: timestamps t0 + i / fs, bit for bit
    got_i: list[float] = []
    stamps: list[float] = []
    rows: list[np.ndarray] = []
    for dt in steps:
        clock.advance(dt)
        ch = src.pull()
        stamps += ch.timestamps.tolist()
        rows += list(ch.samples)
    got_i = np.round((np.array(stamps) - 0.3) * 1000.0).tolist()
    idx = np.array(got_i, dtype=int)
    assert np.all(np.diff(idx) == 1) and (idx.size == 0 or idx[0] == 0)
    # single-sample chunks take a scalar path: the same float64 arithmetic as the arange form
    np.testing.assert_array_equal(np.array(stamps), 0.3 + np.arange(idx.size) / 1000.0)
    if idx.size:
        np.testing.assert_array_equal(np.array(rows), x[idx % 37])


def test_warm_up_loads_the_kernels_for_the_types_a_pull_delivers(monkeypatch: pytest.MonkeyPatch) -> None:
    """numba loads a kernel's machine code for the argument types of its first call (~3 ms from
    the cache): ``warm_up`` must make that call, so the first cycle's guard and hold calls find
    their code loaded. Fresh kernels (no signature yet) stand in for the module's."""
    from myocollab import jit
    from myocollab.runtime import sources

    for name in ("_chunk_in_order", "_hold_push", "_hold_align"):
        monkeypatch.setattr(sources, name, jit.Kernel(getattr(sources, name).py_func))
    guard, ang_guard, hold = InputGuard("emg", 6), InputGuard("angles", 3), SampleHold(3)
    for part in (guard, ang_guard, hold):
        part.warm_up()
    kernels = (sources._chunk_in_order, sources._hold_push, sources._hold_align)
    loaded = [len(k.compiled().signatures) for k in kernels]
    assert all(n >= 1 for n in loaded)
    assert not hold.started  # the warm-up used scratch buffers
    clock = FakeClock(0.0)
    emg = ArraySource(np.ones((100, 6)), 1000.0, clock)
    ang = ArraySource(np.ones((100, 3)), 1000.0, clock)
    for _ in range(3):  # a one-sample and a many-sample pull, as at 1 ms and 50 ms cycles
        res = guard.check(emg.pull())
        hold.push(ang_guard.check(ang.pull()))
        hold.align(res.timestamps)
        clock.advance(0.02)
    assert [len(k.compiled().signatures) for k in kernels] == loaded


def test_the_loop_loads_the_actor_critic_kernel_before_the_first_cycle(monkeypatch: pytest.MonkeyPatch) -> None:
    """The trained actor's kernel (``runtime run`` with ``controller.kind = actor_critic``) is
    loaded by the loop's constructor (``ImitationACController.warm_up``), not in the first cycle
    (~5 ms from the cache there: a deadline miss at 1 ms). A fresh kernel stands in for the module's."""
    from myocollab import jit
    from myocollab.control import actor_critic
    from myocollab.control.actor_critic import ACConfig, ImitationACController, ImitationActorCritic
    from myocollab.runtime.factory import NullForceSource
    from myocollab.runtime.loop import OnlineLoop
    from myocollab.runtime.robot import KinematicRobot

    monkeypatch.setattr(actor_critic, "_actor_mean", jit.Kernel(actor_critic._actor_mean.py_func))
    agent = ImitationActorCritic(ACConfig(buffer_capacity=64), seed=3)
    clock = FakeClock(0.0)
    force = 5.0 * np.sin(np.linspace(0.0, 3.0, 200))[:, None] * np.ones(3)
    loop = OnlineLoop(emg=ArraySource(np.ones((200, 6)), 1000.0, clock), force_stream=ArraySource(force, 1000.0, clock),
                      force_source=NullForceSource(), controller=ImitationACController(agent),
                      robot=KinematicRobot(clock), clock=clock, cycle_s=0.001)
    kernel = actor_critic._actor_mean.compiled()
    loaded = len(kernel.signatures)
    assert loaded >= 1
    for _ in range(5):
        clock.advance(0.001)
        v = loop.step().record.v_request_m_s
    assert np.all(np.isfinite(v)) and np.any(v != 0.0)  # the actor ran in the cycles
    assert len(kernel.signatures) == loaded


def test_run_options_are_the_loop_keywords_of_the_configuration() -> None:
    """``runtime run`` and the soak pass ``RuntimeConfig.run_options()`` to ``OnlineLoop.run``."""
    import inspect

    from myocollab.runtime.loop import OnlineLoop

    slow, fast = RuntimeConfig(cycle_s=0.05, warm_stages=False), RuntimeConfig(cycle_s=0.001)
    assert slow.run_options() == {"ingest_s": slow.ingest_s, "ingest_lead_s": slow.ingest_lead_s, "warm_stages": False}
    assert fast.run_options()["ingest_s"] == 0.0 and fast.run_options()["warm_stages"] is True  # 1 ms: no pre-ingest
    assert set(slow.run_options()) <= set(inspect.signature(OnlineLoop.run).parameters)

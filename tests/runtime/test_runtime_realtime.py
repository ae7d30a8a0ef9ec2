"""Real-time scheduling of the loop's thread (``runtime.realtime``): config, refusal, restore."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest
from runtime_fakes import tiny_world
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.runtime import realtime as rtmod
from myocollab.runtime.clock import PerfClock
from myocollab.runtime.config import RealtimeConfig, config_from_dict, load_config
from myocollab.runtime.realtime import RealtimeUnavailable, realtime_scheduling

linux = pytest.mark.skipif(
    not hasattr(os, "sched_setscheduler"),
    reason="real-time scheduling is Linux-only: this platform has no os.sched_setscheduler (the module refuses it there)",
)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"priority": -1}, "priority"), ({"priority": 100}, "priority"), ({"cpu": -2}, "cpu")],
)
def test_config_validation_names_the_field(kwargs: dict[str, int], field: str) -> None:
    with pytest.raises(ValueError, match=f"RealtimeConfig.{field}"):
        RealtimeConfig(**kwargs)


def test_config_file_section_and_unknown_key(tmp_path: Path) -> None:
    cfg = config_from_dict({"realtime": {"priority": 40, "cpu": 1, "lock_memory": False}})
    assert cfg.realtime == RealtimeConfig(priority=40, cpu=1, lock_memory=False) and cfg.realtime.enabled
    with pytest.raises(ValueError, match=r"config.realtime: unknown key\(s\) \['prio'\]"):
        config_from_dict({"realtime": {"prio": 40}})
    bad = tmp_path / "rt.toml"
    bad.write_text("[realtime]\npriority = 120\n")
    with pytest.raises(ValueError, match="priority must be in 0..99"):
        load_config(bad)
    assert not load_config(Path(__file__).parents[2] / "configs" / "runtime_default.toml").realtime.enabled


def test_priority_zero_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*a: object) -> None:
        raise AssertionError("must not be called")

    monkeypatch.setattr(rtmod.os, "sched_setscheduler", forbidden, raising=False)
    with realtime_scheduling(RealtimeConfig()) as st:
        assert st.policy == "SCHED_OTHER" and st.priority == 0 and not st.refused


@linux
def test_refusal_warns_and_runs_normal_or_fails_when_required(monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    def refuse(*a: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(rtmod.os, "sched_setscheduler", refuse)
    before = os.sched_getaffinity(0)
    with caplog.at_level(logging.WARNING, logger="myocollab.runtime"):
        with realtime_scheduling(RealtimeConfig(priority=30, lock_memory=False)) as st:
            assert st.policy == "SCHED_OTHER"
            assert len(st.refused) == 1 and "SCHED_FIFO priority 30 refused" in st.refused[0]
    assert "CAP_SYS_NICE" in caplog.text
    cpu = sorted(before)[0]
    with pytest.raises(RealtimeUnavailable, match="SCHED_FIFO priority 30 refused"):
        with realtime_scheduling(RealtimeConfig(priority=30, cpu=cpu, lock_memory=False, required=True)):
            pass  # pragma: no cover - not reached
    assert os.sched_getaffinity(0) == before  # the pinning done before the refusal was undone


@linux
def test_pinning_to_a_missing_cpu_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[object, ...]] = []
    monkeypatch.setattr(rtmod.os, "sched_setscheduler", lambda *a: calls.append(a))
    monkeypatch.setattr(rtmod.os, "sched_getscheduler", lambda pid: os.SCHED_OTHER)
    with realtime_scheduling(RealtimeConfig(priority=10, cpu=4095, lock_memory=False)) as st:
        assert st.policy == "SCHED_FIFO" and any("pinning to CPU 4095 refused" in r for r in st.refused)
    assert calls[0][1] == os.SCHED_FIFO and calls[-1][1] == os.SCHED_OTHER  # restored on exit


@linux
def test_real_fifo_is_applied_and_restored() -> None:
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, before[0], os.sched_param(before[1]))
    except PermissionError:
        pytest.skip("this process may not use SCHED_FIFO (needs root or CAP_SYS_NICE); the refusal path is tested above")
    cpu = sorted(before[2])[-1]
    with realtime_scheduling(RealtimeConfig(priority=5, cpu=cpu, lock_memory=False)) as st:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO and os.sched_getparam(0).sched_priority == 5
        assert os.sched_getaffinity(0) == {cpu} and st.cpus == [cpu] and not st.refused
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0)) == before


def test_realtime_clock_sleeps_and_loop_refuses_a_spinning_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    assert PerfClock.for_cycle(0.001, realtime=True).spin_s == 2e-4
    assert PerfClock.for_cycle(0.05, realtime=True).spin_s == 2e-4
    loop, clock, _ = tiny_world(1.0, cycle_s=0.001)
    loop.clock = PerfClock.for_cycle(0.001)  # spins whole cycles
    with pytest.raises(ValueError, match="throttled by the kernel"):
        loop.run(n_cycles=3, realtime=RealtimeConfig(priority=10))
    loop.clock = clock
    applied: list[int] = []
    monkeypatch.setattr(rtmod.os, "sched_setscheduler", lambda pid, pol, p: applied.append(pol), raising=False)
    monkeypatch.setattr(rtmod.os, "sched_getscheduler", lambda pid: 0, raising=False)
    monkeypatch.setattr(rtmod.os, "sched_getparam", lambda pid: os.sched_param(0), raising=False)
    stats = loop.run(n_cycles=3, realtime=RealtimeConfig(priority=10, lock_memory=False))
    assert stats.cycles == 3 and stats.realtime["policy"] == "SCHED_FIFO" and stats.realtime["priority"] == 10
    assert stats.summary()["realtime"] == stats.realtime
    assert len(applied) == 2  # FIFO for the run, the previous policy after it


def test_cli_rejects_a_bad_priority() -> None:
    out = CliRunner().invoke(app, ["runtime", "run", "--duration", "1", "--no-view", "--record", "", "--realtime-priority", "120"])
    assert out.exit_code == 2 and "--realtime-priority" in out.output and "0..99" in out.output


class _FakeLibc:
    def __init__(self, rc: int) -> None:
        self.rc = rc
        self.calls: list[str] = []

    def mlockall(self, flags: int) -> int:
        self.calls.append(f"mlockall {flags}")
        return self.rc

    def munlockall(self) -> int:
        self.calls.append("munlockall")
        return 0


@linux
@pytest.mark.parametrize("rc", [0, -1])
def test_memory_lock_applied_and_released_or_refused(monkeypatch: pytest.MonkeyPatch, rc: int) -> None:
    libc = _FakeLibc(rc)
    monkeypatch.setattr(rtmod, "_libc", lambda: libc)
    monkeypatch.setattr(rtmod.os, "sched_setscheduler", lambda *a: None)
    monkeypatch.setattr(rtmod.os, "sched_getscheduler", lambda pid: os.SCHED_OTHER)
    with realtime_scheduling(RealtimeConfig(priority=10, lock_memory=True)) as st:
        assert st.memory_locked == (rc == 0)
        assert (not st.refused) if rc == 0 else ("mlockall refused" in st.refused[0] and "ulimit -l" in st.refused[0])
    assert libc.calls == (["mlockall 3", "munlockall"] if rc == 0 else ["mlockall 3"])

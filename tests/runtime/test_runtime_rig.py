"""Runtime session logs carry the run's rig (issue 13); config, checkpoint and log mismatches are refused."""

from __future__ import annotations

import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

from myocollab.control.actor_critic import ACConfig, ImitationActorCritic
from myocollab.rig import Rig, RigMismatch, RigNotice
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ControllerConfig, RuntimeConfig, SafetyConfig
from myocollab.runtime.recorder import read_session
from myocollab.runtime.safety import OperatorStop
from myocollab.runtime.session import check_config_rig, check_session_rig, open_live_session, session_rig
from myocollab.runtime.sources import ArraySource


def _record(cfg: RuntimeConfig, path: Path, rig: Rig | None = None) -> None:
    clock = FakeClock()
    emg = np.random.default_rng(0).standard_normal((2000, 6)) * 0.05
    sources = {"emg": ArraySource(emg, cfg.emg_fs_hz, clock, name="emg"),
               "angles": ArraySource(np.zeros((2000, 4)), cfg.emg_fs_hz, clock, name="angles")}
    live = open_live_session(cfg, operator=OperatorStop(), clock=clock, record_path=path, sources=sources, rig=rig)
    try:
        live.loop.run(n_cycles=5)
    finally:
        live.close()
        if live.loop.recorder is not None:
            live.loop.recorder.close()


def test_session_log_stores_the_rig_and_refuses_another(tmp_path: Path) -> None:
    cfg = RuntimeConfig()
    rig = cfg.rig().with_participant(seed=5)
    _record(cfg, tmp_path / "s.h5", rig)
    log = read_session(tmp_path / "s.h5")
    assert session_rig(log) == rig
    assert check_session_rig(log, rig.with_participant(seed=1)) == rig  # timing and limits agree
    with pytest.raises(RigMismatch, match=r"timing.control_cycle_s: session log .*s.h5 0.05 vs this rig 0.02"):
        check_session_rig(log, Rig.build(control_cycle_s=0.02))


def test_session_log_written_before_rigs_takes_its_config(tmp_path: Path) -> None:
    cfg = RuntimeConfig(cycle_s=0.02)
    _record(cfg, tmp_path / "old.h5")
    with h5py.File(tmp_path / "old.h5", "a") as f:
        del f.attrs["rig_json"]
    with pytest.warns(RigNotice, match="stores no rig"):
        assert session_rig(read_session(tmp_path / "old.h5")).timing.control_cycle_s == 0.02


def test_rig_must_agree_with_the_runtime_config() -> None:
    cfg = RuntimeConfig(safety=SafetyConfig(v_max_m_s=0.01))
    assert check_config_rig(cfg, None).limits.v_max_m_s == 0.01
    with pytest.raises(RigMismatch, match="limits.v_max_m_s: the runtime config 0.01 vs this rig 0.02"):
        check_config_rig(cfg, Rig())


def test_live_session_refuses_a_checkpoint_of_another_cycle(tmp_path: Path) -> None:
    small = dict(hidden_units=8, batch_per_partition=4, buffer_capacity=100, learning_starts=4, bc_epochs=0, bc_coef=0.0)
    ImitationActorCritic(ACConfig(cycle_s=0.02, **small), seed=0).save(tmp_path / "ctl")
    cfg = RuntimeConfig(controller=ControllerConfig(kind="actor_critic", path=str(tmp_path / "ctl")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RigNotice)
        with pytest.raises(RigMismatch, match="timing.control_cycle_s: the controller checkpoint 0.02 vs this rig 0.05"):
            _record(cfg, tmp_path / "x.h5")


def test_simulated_robot_advances_one_rig_cycle_per_command() -> None:
    from myocollab.runtime.config import RobotConfig
    from myocollab.runtime.factory import build_robot

    robot = build_robot(RobotConfig(kind="mujoco"), FakeClock(), Rig.build(control_cycle_s=0.02))
    t0 = robot.read_state().t_s
    robot.send_velocity(np.zeros(3))
    assert robot.read_state().t_s - t0 == pytest.approx(0.02)
    robot = build_robot(RobotConfig(kind="mujoco"), FakeClock())  # the built-in rig: 50 ms
    t0 = robot.read_state().t_s
    robot.send_velocity(np.zeros(3))
    assert robot.read_state().t_s - t0 == pytest.approx(0.05)


def test_emg_stream_of_another_nominal_rate_is_refused() -> None:
    from types import SimpleNamespace

    from myocollab.runtime.session import check_stream_rate

    check_stream_rate(SimpleNamespace(name="emg", nominal_srate_hz=1000.0), Rig())
    check_stream_rate(SimpleNamespace(name="emg", nominal_srate_hz=0.0), Rig())  # irregular: not checked
    with pytest.raises(RigMismatch, match="EMG stream 'emg' .*nominal rate 2000 vs this rig 1000"):
        check_stream_rate(SimpleNamespace(name="emg", nominal_srate_hz=2000.0), Rig())

"""The runtime CLI and the loop with the real offline pipeline (force model, fuzzy, ADC)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ForceConfig, RuntimeConfig, config_to_json
from myocollab.runtime.factory import build_pipeline
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.recorder import SessionRecorder, read_session
from myocollab.runtime.replay import replay_session
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.safety import SafetyLayer
from myocollab.runtime.sources import ArraySource

runner = CliRunner()


@pytest.fixture(scope="module")
def sim_and_model(tmp_path_factory: pytest.TempPathFactory):
    torch.set_num_threads(1)
    from myocollab.force.io import save_model
    from myocollab.force.registry import make_estimator
    from myocollab.sim.participant import Participant

    rec = Participant(0).simulate_session(8.0, 0)
    d = tmp_path_factory.mktemp("model")
    path = save_model(make_estimator("fos").fit(rec), d / "fos")
    return Participant(0).simulate_session(3.5, 1), path


def _record_session(rec, cfg: RuntimeConfig, path: Path, n_cycles: int = 60) -> None:
    clock = FakeClock()
    pipe = build_pipeline(cfg)
    loop = OnlineLoop(
        emg=ArraySource(rec.emg, rec.fs_hz, clock, name="emg"),
        angles=ArraySource(rec.angles, rec.fs_hz, clock, name="angles"),
        force_source=pipe.force_source,
        controller=pipe.controller,
        classifier=pipe.classifier,
        robot=KinematicRobot(clock),
        clock=clock,
        cycle_s=cfg.cycle_s,
        safety=SafetyLayer(cfg.safety),
        recorder=SessionRecorder(path, {"emg": 6, "angles": 4}, config_to_json(cfg), cfg.cycle_s, 10),
    )
    loop.run(n_cycles=n_cycles)


def test_real_pipeline_streaming_matches_offline_predict(sim_and_model) -> None:
    """The loop's force (streamed in 50 ms chunks) equals the offline model's batch prediction."""
    from myocollab.force.io import load_model

    rec, model_path = sim_and_model
    cfg = RuntimeConfig(force=ForceConfig(kind="model", model_path=str(model_path)))
    clock = FakeClock()
    pipe = build_pipeline(cfg)
    loop = OnlineLoop(
        emg=ArraySource(rec.emg, rec.fs_hz, clock), angles=ArraySource(rec.angles, rec.fs_hz, clock),
        force_source=pipe.force_source, controller=pipe.controller, classifier=pipe.classifier,
        robot=KinematicRobot(clock), clock=clock, cycle_s=0.05,
    )
    forces, consumed = [], 0
    for k in range(60):
        clock.sleep_until(k * 0.05)
        r = loop.step(k * 0.05).record
        consumed += r.n_accepted["emg"]
        forces.append((consumed, r.force_n, r.submotion, r.v_request_m_s, r.dforce_n))
    batch = load_model(model_path).predict(rec).force  # one row per model step (10 EMG samples)
    for consumed, f, _sub, _v, _df in forces[5:]:
        np.testing.assert_allclose(f, batch[consumed // 10 - 1], atol=1e-6)
    # controller and classifier are the control package's own functions
    from myocollab.control.fuzzy import classify_sub_motion

    _, f, sub, v, df = forces[-1]
    np.testing.assert_array_equal(sub, classify_sub_motion(f, df, 10.0, 1.0))
    np.testing.assert_allclose(v, pipe.controller.act(f, df))


def test_cli_replay_info_export(sim_and_model, tmp_path: Path) -> None:
    rec, model_path = sim_and_model
    cfg = RuntimeConfig(force=ForceConfig(kind="model", model_path=str(model_path)))
    p = tmp_path / "s.h5"
    _record_session(rec, cfg, p)
    res = replay_session(str(p))
    assert res.ok(1e-6) and res.n_cycles == 60
    out = runner.invoke(app, ["runtime", "replay", str(p), "--json", str(tmp_path / "r.json")])
    assert out.exit_code == 0, out.output
    assert "reproduced to 1e-06" in out.output
    assert json.loads((tmp_path / "r.json").read_text())["ok"] is True
    out = runner.invoke(app, ["runtime", "info", str(p)])
    assert out.exit_code == 0 and "cycles 60" in out.output and "complete" in out.output
    out = runner.invoke(app, ["runtime", "export", str(p), str(tmp_path / "inputs.npz")])
    assert out.exit_code == 0, out.output
    from myocollab.data.io import read_recording

    back = read_recording(tmp_path / "inputs.npz")
    n = read_session(p).streams["emg"].samples.shape[0]
    np.testing.assert_allclose(back.emg, rec.emg[:n])


def test_cli_replay_with_other_model_fails(sim_and_model, tmp_path: Path) -> None:
    rec, model_path = sim_and_model
    cfg = RuntimeConfig(force=ForceConfig(kind="model", model_path=str(model_path)))
    p = tmp_path / "s.h5"
    _record_session(rec, cfg, p, n_cycles=30)
    from myocollab.force.io import save_model
    from myocollab.force.registry import make_estimator

    other = save_model(make_estimator("fos", lags=(0,)).fit(rec), tmp_path / "other")
    out = runner.invoke(app, ["runtime", "replay", str(p), "--model", str(other)])
    assert out.exit_code == 2 and "differs from the log" in out.output


def test_cli_errors_exit_2(tmp_path: Path) -> None:
    out = runner.invoke(app, ["runtime", "replay", str(tmp_path / "none.h5")])
    assert out.exit_code == 2 and "not found" in out.output
    bad = tmp_path / "bad.toml"
    bad.write_text('[safety]\nv_max_m_s = 0.5\n')
    out = runner.invoke(app, ["runtime", "run", "--config", str(bad), "--duration", "1"])
    assert out.exit_code == 2 and "v_max_m_s" in out.output
    out = runner.invoke(app, ["stream", "simulate", "--seconds", "0"])
    assert out.exit_code == 2 and "--seconds" in out.output


@pytest.mark.lsl
def test_cli_run_without_streams_fails_clearly(tmp_path: Path) -> None:
    cfg = tmp_path / "c.json"
    d = RuntimeConfig().to_dict()
    d["lsl"]["resolve_timeout_s"] = 0.3
    d["lsl"]["emg"]["name"] = "no_such_stream_xyz"
    cfg.write_text(json.dumps(d))
    out = runner.invoke(app, ["runtime", "run", "--config", str(cfg), "--duration", "1", "--no-view", "--record", ""])
    assert out.exit_code == 2 and "no_such_stream_xyz" in out.output and "found within 0.3 s" in out.output


def test_cli_default_config(tmp_path: Path) -> None:
    out = runner.invoke(app, ["runtime", "default-config"])
    assert out.exit_code == 0 and "cycle_s = 0.05" in out.output
    target = tmp_path / "rt.toml"
    assert runner.invoke(app, ["runtime", "default-config", str(target)]).exit_code == 0
    from myocollab.runtime.config import load_config

    assert load_config(target).to_dict() == RuntimeConfig().to_dict()
    assert runner.invoke(app, ["runtime", "default-config", str(target)]).exit_code == 2


def test_actor_critic_controller_from_checkpoint(tmp_path: Path) -> None:
    from myocollab.control.actor_critic import ACConfig, ImitationActorCritic
    from myocollab.runtime.config import ControllerConfig
    from myocollab.runtime.factory import build_controller

    torch.set_num_threads(1)
    agent = ImitationActorCritic(ACConfig(force_max_n=12.0, dforce_max_n=2.0, buffer_capacity=64), seed=3)
    agent.save(tmp_path / "ac")
    ctrl, classify = build_controller(ControllerConfig(kind="actor_critic", path=str(tmp_path / "ac")), 0.05, 0.02)
    v = ctrl.act(np.array([5.0, -3.0, 0.0]), np.array([0.5, 0.0, -0.2]))
    assert v.shape == (3,) and np.all(np.isfinite(v)) and np.all(np.abs(v) <= 0.02)
    from myocollab.control.actor_critic import ImitationACController

    np.testing.assert_array_equal(v, ImitationACController(agent).act(np.array([5.0, -3.0, 0.0]), np.array([0.5, 0.0, -0.2])))
    from myocollab.control.fuzzy import classify_sub_motion

    f, df = np.array([5.0, -3.0, 0.0]), np.array([0.5, 0.0, -0.2])
    np.testing.assert_array_equal(classify(f, df), classify_sub_motion(f, df, 12.0, 2.0))
    with pytest.raises(FileNotFoundError, match="controller.path"):
        build_controller(ControllerConfig(kind="actor_critic", path=str(tmp_path / "none")), 0.05, 0.02)


@pytest.mark.lsl
@pytest.mark.slow
@pytest.mark.timeout(90)
def test_cli_run_live_and_sigterm_stops_robot(tmp_path: Path) -> None:
    """`runtime run` against published streams; SIGTERM ends it with the robot stopped."""
    import os
    import signal
    import subprocess
    import sys
    import threading
    import time
    import uuid

    from myocollab.data.recording import Recording
    from myocollab.runtime.publish import publish_recording
    from myocollab.runtime.safety import Stop

    prefix = f"t{uuid.uuid4().hex[:8]}_"
    n = 30000
    t = np.arange(n) / 1000.0
    rec = Recording(
        t=t, emg=0.1 * np.random.default_rng(0).standard_normal((n, 6)), fs_hz=1000.0,
        angles=np.zeros((n, 4)), force=np.column_stack([4 * np.sin(t), np.ones(n), np.zeros(n)]),
    )
    stop = threading.Event()
    pub = threading.Thread(target=publish_recording, args=(rec,), kwargs={"seconds": 30.0, "stop": stop, "prefix": prefix})
    pub.start()
    d = RuntimeConfig().to_dict()
    for key in ("emg", "angles", "force_sensor"):
        d["lsl"][key]["name"] = prefix + d["lsl"][key]["name"]
    d["lsl"]["force_outlet"] = prefix + "fe"
    d["lsl"]["velocity_outlet"] = prefix + "vc"
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps(d))
    session, summary = tmp_path / "s.h5", tmp_path / "summary.json"
    env = {**os.environ, "LSLAPICFG": os.environ["LSLAPICFG"]}
    proc = subprocess.Popen(
        [sys.executable, "-m", "myocollab", "runtime", "run", "--config", str(cfg), "--no-view",
         "--record", str(session), "--summary-json", str(summary)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        deadline = time.monotonic() + 45.0
        n_cycles = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if session.exists():
                try:
                    n_cycles = read_session(session).n_cycles
                except (OSError, ValueError, KeyError):
                    n_cycles = 0
                if n_cycles >= 40:
                    break
            time.sleep(0.1)
        assert n_cycles >= 40, proc.stdout.read() if proc.poll() is not None else "no cycles in time"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        stop.set()
        pub.join(timeout=5)
    assert proc.returncode == 0, out
    summ = json.loads(summary.read_text())
    assert summ["operator_stop"] == "signal SIGTERM" and summ["cycles"] >= 40
    s = read_session(session)
    assert s.complete
    assert s.cycles["flags"][-1] & Stop.OPERATOR
    np.testing.assert_array_equal(s.cycles["v_command_m_s"][-1], np.zeros(3))
    assert np.any(s.cycles["v_command_m_s"][:-1] != 0)  # it did move before the stop

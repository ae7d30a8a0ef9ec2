"""The estimated-path deviations online (issue 12): descent deadband and policy damping in the
runtime's controller configuration, built in the offline order, recorded and replayed exactly."""

from __future__ import annotations

import copy
import json
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np
import pytest
import torch
from runtime_fakes import tiny_world

from myocollab.config import DEADBAND_DOWN_N
from myocollab.control.actor_critic import ACConfig, ImitationACController, ImitationActorCritic
from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.control.damping import DampedController
from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import (
    ControllerConfig,
    RuntimeConfig,
    SafetyConfig,
    config_from_dict,
    config_to_json,
    load_config,
)
from myocollab.runtime.factory import build_controller, build_pipeline
from myocollab.runtime.safety import OperatorStop, SafetyLayer, Stop
from myocollab.runtime.sources import ArraySource

SMALL = dict(hidden_units=8, batch_per_partition=4, buffer_capacity=64, learning_starts=4, bc_epochs=0, bc_coef=0.0)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny untrained actor-critic saved as ``runtime run`` loads it (default cycle and limits)."""
    torch.set_num_threads(1)
    path = tmp_path_factory.mktemp("ac") / "ac"
    ImitationActorCritic(ACConfig(force_max_n=12.0, dforce_max_n=2.0, **SMALL), seed=3).save(path)
    return path


def _forces(seed: int, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(F, dF), each (n, 3) N: lateral +-4 N, vertical from a pull of 2 N to a push of 14 N (the
    deadband's whole range at onset 2.5-4 N); dF is the per-cycle difference as the loop forms it."""
    rng = np.random.default_rng(seed)
    f = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-14, 2, n)])
    df = np.vstack([np.zeros(3), np.diff(f, axis=0)])
    return f, df


# ---------------------------------------------------------------- configuration


def test_defaults_are_off_and_the_onset_default_is_the_deadbands() -> None:
    c = ControllerConfig()
    assert (c.descent_deadband_n, c.policy_damping) == (0.0, 0.0)
    default_down = {f.name: f.default for f in fields(DescentDeadband)}["down_n"]
    assert c.deadband_down_n == DEADBAND_DOWN_N == default_down


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"descent_deadband_n": -1.0}, r"ControllerConfig\.descent_deadband_n must be 0 \(off\) or a finite number > 0, got -1\.0"),
        ({"descent_deadband_n": float("nan")}, r"ControllerConfig\.descent_deadband_n must be 0 \(off\) or a finite number > 0, got nan"),
        ({"descent_deadband_n": float("inf")}, r"ControllerConfig\.descent_deadband_n must be 0 \(off\) or a finite number > 0, got inf"),
        ({"descent_deadband_n": True}, r"ControllerConfig\.descent_deadband_n must be a number, got True"),
        ({"descent_deadband_n": "3"}, r"ControllerConfig\.descent_deadband_n must be a number, got '3'"),
        ({"descent_deadband_n": 3.0, "deadband_down_n": 0.0}, r"ControllerConfig\.deadband_down_n must be a finite number > 0, got 0\.0"),
        ({"descent_deadband_n": 3.0, "deadband_down_n": -2.5}, r"ControllerConfig\.deadband_down_n must be a finite number > 0, got -2\.5"),
        ({"descent_deadband_n": 3.0, "deadband_down_n": float("inf")}, r"ControllerConfig\.deadband_down_n must be a finite number > 0, got inf"),
        ({"deadband_down_n": 2.5}, r"ControllerConfig\.deadband_down_n \(= 2\.5\) sets the descent deadband's onset: it needs descent_deadband_n > 0"),
        ({"deadband_down_n": None}, r"ControllerConfig\.deadband_down_n must be a number, got None"),
        ({"kind": "actor_critic", "path": "x", "policy_damping": -1.0}, r"ControllerConfig\.policy_damping must be 0 \(off\) or a finite number > 0, got -1\.0"),
        ({"kind": "actor_critic", "path": "x", "policy_damping": float("nan")}, r"ControllerConfig\.policy_damping must be 0 \(off\) or a finite number > 0, got nan"),
        ({"kind": "actor_critic", "path": "x", "policy_damping": False}, r"ControllerConfig\.policy_damping must be a number, got False"),
        ({"kind": "adc", "policy_damping": 1.0}, r"ControllerConfig\.policy_damping \(= 1\.0\) applies to kind 'actor_critic' only, got kind 'adc' \(ADC's command already has the derivative term\)"),
        ({"kind": "zero", "policy_damping": 0.5}, r"ControllerConfig\.policy_damping \(= 0\.5\) applies to kind 'actor_critic' only, got kind 'zero' \(it commands rest\)"),
    ],
)
def test_validation_errors_name_the_field_and_value(kw: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ControllerConfig(**kw)
    with pytest.raises(ValueError, match=r"^cfg\.toml\.controller: " + message):  # as a config file reports it
        config_from_dict({"controller": kw}, where="cfg.toml")


def test_valid_settings_are_stored_as_floats() -> None:
    c = ControllerConfig(kind="actor_critic", path="x", descent_deadband_n=3, deadband_down_n=2.5, policy_damping=1)
    assert (c.descent_deadband_n, c.deadband_down_n, c.policy_damping) == (3.0, 2.5, 1.0)
    assert all(type(v) is float for v in (c.descent_deadband_n, c.deadband_down_n, c.policy_damping))
    assert ControllerConfig(kind="adc", descent_deadband_n=1.5).descent_deadband_n == 1.5  # the deadband: any kind
    assert ControllerConfig(kind="zero", descent_deadband_n=1.5, deadband_down_n=3.0).deadband_down_n == 3.0


def test_config_round_trips_and_old_configs_load_with_the_deviations_off(tmp_path: Path) -> None:
    cfg = RuntimeConfig(controller=ControllerConfig(kind="actor_critic", path="ac", descent_deadband_n=3.0,
                                                    deadband_down_n=2.5, policy_damping=0.25))
    d = cfg.to_dict()
    assert d["controller"]["descent_deadband_n"] == 3.0 and d["controller"]["deadband_down_n"] == 2.5
    assert d["controller"]["policy_damping"] == 0.25
    assert config_from_dict(d) == cfg
    p = tmp_path / "c.json"
    p.write_text(config_to_json(cfg))
    assert load_config(p) == cfg
    toml = tmp_path / "c.toml"
    toml.write_text('[controller]\nkind = "actor_critic"\npath = "ac"\ndescent_deadband_n = 3.0\n'
                    "deadband_down_n = 2.5\npolicy_damping = 0.25\n")
    assert load_config(toml).controller == cfg.controller
    # a config (or a session log's config_json) written before the keys existed
    old = RuntimeConfig().to_dict()
    for key in ("descent_deadband_n", "deadband_down_n", "policy_damping"):
        del old["controller"][key]
    assert config_from_dict(json.loads(json.dumps(old))) == RuntimeConfig()


# ---------------------------------------------------------------- build_controller


def test_defaults_build_exactly_the_old_controllers(checkpoint: Path) -> None:
    adc, _ = build_controller(ControllerConfig(), 0.05, 0.02)
    assert type(adc) is AdaptiveAdmittanceController
    ac, classify = build_controller(ControllerConfig(kind="actor_critic", path=str(checkpoint)), 0.05, 0.02)
    assert type(ac) is ImitationACController
    assert classify.__self__ is ac.agent.classifier  # type: ignore[attr-defined]


def test_wrapping_order_and_the_inner_parts(checkpoint: Path) -> None:
    cfg = ControllerConfig(kind="actor_critic", path=str(checkpoint), adc_kp_min_mm_s_n=0.7, adc_kp_max_mm_s_n=1.9,
                           adc_f_min_n=0.5, adc_f_max_n=12.0, descent_deadband_n=3.0, deadband_down_n=2.5,
                           policy_damping=0.25)
    ctrl, classify = build_controller(cfg, 0.05, 0.02)
    assert type(ctrl) is DeadbandController
    assert ctrl.deadband == DescentDeadband(3.0, 2.5)
    damped = ctrl.inner
    assert type(damped) is DampedController and damped.scale == 0.25
    assert type(damped.inner) is ImitationACController
    adc = damped.adc
    assert (adc.kp_min_mm_s_n, adc.kp_max_mm_s_n, adc.f_min_n, adc.f_max_n, adc.cycle_s, adc.v_max_m_s) == (
        0.7, 1.9, 0.5, 12.0, 0.05, 0.02)
    assert classify.__self__ is damped.inner.agent.classifier  # type: ignore[attr-defined]  # unchanged
    # what the loop and the session use on the controller reaches the policy through both wrappers
    assert ctrl.agent is damped.inner.agent and ctrl.nonfinite_commands_ == 0 and ctrl.name == "proposed"
    assert ctrl.warm_up.__self__ is damped.inner  # the loop's warm-up warms the policy's kernel
    only_damped, _ = build_controller(ControllerConfig(kind="actor_critic", path=str(checkpoint), policy_damping=1.0), 0.05, 0.02)
    assert type(only_damped) is DampedController and type(only_damped.inner) is ImitationACController
    only_db, _ = build_controller(ControllerConfig(descent_deadband_n=1.5), 0.05, 0.02)
    assert type(only_db) is DeadbandController and type(only_db.inner) is AdaptiveAdmittanceController
    assert only_db.deadband == DescentDeadband(1.5, 4.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_runtime_commands_equal_the_offline_wrapping_bit_for_bit(checkpoint: Path, seed: int) -> None:
    cfg = ControllerConfig(kind="actor_critic", path=str(checkpoint), descent_deadband_n=3.0, deadband_down_n=2.5,
                           policy_damping=1.0)
    online, _ = build_controller(cfg, 0.05, 0.02)
    adc = AdaptiveAdmittanceController(0.5, 2.0, 1.0, 15.0, cycle_s=0.05, v_max_m_s=0.02)
    offline = DeadbandController(DampedController(ImitationACController.load(checkpoint), adc, 1.0),
                                 DescentDeadband(3.0, down_n=2.5))
    plain = ImitationACController.load(checkpoint)
    f, df = _forces(seed)
    online.reset()
    offline.reset()
    v_on = np.array([online.act(f[k], df[k]) for k in range(len(f))])
    v_off = np.array([offline.act(f[k], df[k]) for k in range(len(f))])
    np.testing.assert_array_equal(v_on, v_off)
    v_plain = np.array([plain.act(f[k], df[k]) for k in range(len(f))])
    assert np.count_nonzero(np.any(v_on != v_plain, axis=1)) > len(f) // 2  # the deviations act
    assert np.all(np.abs(v_on) <= 0.02)
    # reset clears the deadband's memory: a second pass repeats the first exactly
    online.reset()
    np.testing.assert_array_equal(np.array([online.act(f[k], df[k]) for k in range(len(f))]), v_on)


def test_adc_with_the_deadband_by_hand() -> None:
    """ADC behind a 3 N deadband at onset 4 N: a 10 N push is past 2 x onset (radius 3 N), so a
    1 N lateral force is removed, and dF carries the change of the correction (dF' = dF + corr - last corr)."""
    ctrl, _ = build_controller(ControllerConfig(descent_deadband_n=3.0), 0.05, 0.02)
    adc = AdaptiveAdmittanceController(0.5, 2.0, 1.0, 15.0, cycle_s=0.05, v_max_m_s=0.02)
    v1 = ctrl.act(np.array([1.0, 0.0, -10.0]), np.zeros(3))  # correction -1 N on x, from none
    np.testing.assert_array_equal(v1, adc.act(np.array([0.0, 0.0, -10.0]), np.array([-1.0, 0.0, 0.0])))
    # next cycle: push relaxes to 5 N (radius 3 * (5 - 4) / 4 = 0.75 N) with 2 N lateral -> 1.25 N passes;
    # the controller's dF_x is 1 - 0.75 + 1 = 1.25 (the filtered difference 1.25 - 0), not the raw 2 - 1
    v2 = ctrl.act(np.array([2.0, 0.0, -5.0]), np.array([1.0, 0.0, 5.0]))
    np.testing.assert_array_equal(v2, adc.act(np.array([1.25, 0.0, -5.0]), np.array([1.25, 0.0, 5.0])))


def test_build_pipeline_keeps_the_deviations_with_a_controller_override(checkpoint: Path) -> None:
    cfg = RuntimeConfig(controller=ControllerConfig(descent_deadband_n=2.0, deadband_down_n=3.0))
    p = build_pipeline(cfg, controller_path=str(checkpoint))  # `runtime replay --controller`
    assert type(p.controller) is DeadbandController and type(p.controller.inner) is ImitationACController
    assert p.description["descent_deadband_n"] == 2.0 and p.description["policy_damping"] == 0.0


# ---------------------------------------------------------------- in the loop


def test_safety_clamp_applies_to_the_wrapped_controller() -> None:
    """The loop's safety layer clamps (and stops on > 50 N) what the wrapped controller requests."""
    ctrl, _ = build_controller(ControllerConfig(descent_deadband_n=3.0, deadband_down_n=2.5), 0.05, 0.02)
    clock = FakeClock(0.0)
    t = np.arange(3001) / 1000.0
    # a 10 N push (the deadband full: radius 3 N) with 12 N lateral for 1 s, then 2 N lateral
    force = np.column_stack([np.where(t < 1.0, 12.0, 2.0), np.full_like(t, 1.0), np.full_like(t, -10.0)])
    force[2500:] = [0.0, 0.0, -60.0]  # then an estimated force above the 50 N stop
    stream = ArraySource(force, 1000.0, clock, name="force")
    loop, _, _ = tiny_world(3.0, clock=clock, controller=ctrl, force_stream=stream,
                            safety=SafetyLayer(SafetyConfig(v_max_m_s=0.005)))
    recs = []
    loop.run(n_cycles=58, on_cycle=lambda r: recs.append(r.record))
    req = np.array([r.v_request_m_s for r in recs])
    cmd = np.array([r.v_command_m_s for r in recs])
    assert np.abs(req).max() > 0.005  # ADC asks for more than this loop's limit ...
    assert np.abs(cmd).max() <= 0.005  # ... and the command is clamped
    clamped = np.array([bool(r.flags & Stop.CLAMPED) for r in recs])
    assert clamped.any()
    stopped = np.array([bool(r.flags & Stop.FORCE) for r in recs])
    assert stopped[-1] and np.all(cmd[stopped] == 0.0)
    # a lateral force inside the full deadband (push >= 5 N, |F_xy| <= 3 N) two cycles in a row
    # (so the filtered dF_xy is zero too): no lateral request
    inside = np.array([-r.force_n[2] >= 5.0 and np.hypot(*r.force_n[:2]) <= 3.0 for r in recs]) & ~stopped
    both = inside[1:] & inside[:-1]
    assert both.sum() >= 20 and np.all(req[1:][both, :2] == 0.0)
    assert np.all(req[1:][both, 2] != 0.0)  # the push itself still moves the robot


def test_record_and_replay_with_the_deviations_on(tmp_path: Path, checkpoint: Path) -> None:
    from myocollab.runtime.recorder import read_session
    from myocollab.runtime.replay import replay_log, replay_session
    from myocollab.runtime.session import open_live_session

    ccfg = ControllerConfig(kind="actor_critic", path=str(checkpoint), descent_deadband_n=3.0, deadband_down_n=2.5,
                            policy_damping=1.0)
    cfg = RuntimeConfig(controller=ccfg)  # force.kind "stream": the controller acts on the force stream
    clock = FakeClock(0.0)
    n = 2600
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(4)
    force = np.column_stack([2.5 * np.sin(2 * np.pi * 0.7 * t), 1.5 * np.cos(2 * np.pi * 1.1 * t), -7.0 + 6.0 * np.sin(np.pi * t)])
    force += 0.3 * rng.standard_normal(force.shape)
    sources = {"emg": ArraySource(rng.standard_normal((n, 6)) * 0.05, 1000.0, clock, name="emg"),
               "angles": ArraySource(np.zeros((n, 4)), 1000.0, clock, name="angles"),
               "force": ArraySource(force, 1000.0, clock, name="force")}
    path = tmp_path / "s.h5"
    live = open_live_session(cfg, operator=OperatorStop(), clock=clock, record_path=path, sources=sources)
    try:
        assert type(live.loop.controller) is DeadbandController
        stats = live.loop.run(n_cycles=50, realtime_gc=False, **cfg.run_options())
        assert stats.cycles == 50
    finally:
        live.close()
        if live.loop.recorder is not None:
            live.loop.recorder.close()
    log = read_session(path)
    assert log.config["controller"] == asdict(ccfg)
    res = replay_session(str(path))
    assert res.n_cycles == 50 and res.ok(0.0), res.max_abs_diff
    # the replay depends on the recorded deviations: without them the requests differ
    plain_cfg = config_from_dict({**log.config, "controller": {"kind": "actor_critic", "path": str(checkpoint)}})
    plain = replay_log(log, build_pipeline(plain_cfg))
    assert plain.max_abs_diff["v_request_m_s"] > 1e-4
    assert plain.max_abs_diff["force_n"] == 0.0


def test_the_warm_stages_copy_of_the_wrapped_controller_leaves_it_unchanged(checkpoint: Path) -> None:
    cfg = ControllerConfig(kind="actor_critic", path=str(checkpoint), descent_deadband_n=3.0, policy_damping=1.0)
    ctrl, _ = build_controller(cfg, 0.05, 0.02)
    f, df = _forces(7, 20)
    twin = copy.deepcopy(ctrl)  # what the loop's warmer acts on
    for k in range(10):
        twin.act(f[k], df[k])
    ref, _ = build_controller(cfg, 0.05, 0.02)
    np.testing.assert_array_equal([ctrl.act(f[k], df[k]) for k in range(20)], [ref.act(f[k], df[k]) for k in range(20)])

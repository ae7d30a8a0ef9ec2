"""The simulated operator: minimum-jerk profile, phases, reactions, perception, participants."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.assembly import PHASES, AssemblyConfig, OperatorParams, SimulatedOperator
from myocollab.sim.assembly.operator import min_jerk_profile


def test_min_jerk_profile_hand_values() -> None:
    # L = 0.1 m, v_c = 0.01 m/s, T_a = T_d = 2 s -> cruise 8 s, end at 12 s
    s, v, ph = min_jerk_profile(1.0, 0.1, 0.01, 2.0, 2.0)
    # s(1/2) = 10/8 - 15/16 + 6/32 = 0.5; distance = v_c T_a (2.5 u^4 - 3 u^5 + u^6) at u = 0.5
    assert ph == "accel" and v == pytest.approx(0.005)
    assert s == pytest.approx(0.01 * 2.0 * (2.5 / 16 - 3 / 32 + 1 / 64))
    s, v, ph = min_jerk_profile(5.0, 0.1, 0.01, 2.0, 2.0)
    assert ph == "rapid" and v == pytest.approx(0.01) and s == pytest.approx(0.01 + 0.03)
    s, v, ph = min_jerk_profile(11.0, 0.1, 0.01, 2.0, 2.0)
    assert ph == "decel" and v == pytest.approx(0.005)
    s, v, ph = min_jerk_profile(12.5, 0.1, 0.01, 2.0, 2.0)
    assert ph == "fine" and v == 0.0 and s == pytest.approx(0.1)
    # too short to cruise: the peak speed is lowered, distance still met
    s, v, ph = min_jerk_profile(10.0, 0.01, 0.01, 2.0, 2.0)
    assert s == pytest.approx(0.01)
    _, vpk, _ = min_jerk_profile(2.0, 0.01, 0.01, 2.0, 2.0)
    assert vpk == pytest.approx(0.005)


def test_params_differ_by_seed_and_repeat() -> None:
    a, b = OperatorParams.sample(1), OperatorParams.sample(1)
    c = OperatorParams.sample(2)
    assert a == b and a != c
    for p in (a, c):
        assert 0.15 <= p.reaction_delay_s <= 0.25
        assert max(abs(e) for e in p.perception_error_m) <= 0.005
        assert p.max_force_n <= 40.0


def _drive(op: SimulatedOperator, follow_gain: float, n: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Ideal kinematic robot moving at follow_gain * F / 850 (no physics)."""
    x = op._x0.copy()
    v = np.zeros(3)
    phases, forces, xs = [], [], []
    for _ in range(n):
        out = op.step(x, v)
        v = np.clip(follow_gain * out.force_n / 850.0, -0.02, 0.02)
        x = x + v * op.dt_s
        phases.append(out.phase)
        forces.append(out.force_n)
        xs.append(x.copy())
    return phases, np.asarray(forces), np.asarray(xs)


def test_phases_in_figure6_order_and_speed_limit() -> None:
    cfg = AssemblyConfig()
    op = SimulatedOperator(OperatorParams.sample(0), cfg)
    op.reset(op._x0, np.random.default_rng(0))
    phases, forces, xs = _drive(op, 1.0, 500)
    firsts = [phases.index(p) for p in PHASES]
    assert firsts == sorted(firsts)
    # the plan never asks for more than v_max on any axis
    op.reset(op._x0, np.random.default_rng(0))
    for _ in range(500):
        out = op.step(op._x0, np.zeros(3))
        assert np.all(np.abs(out.v_plan_m_s) <= cfg.v_max_m_s + 1e-12)
        assert np.linalg.norm(out.force_n) <= op.params.max_force_n + 1e-9
    # the operator brings the peg over the hole (lateral alignment before descending)
    assert np.hypot(*xs[-1, :2]) < 0.006


def test_pushes_harder_when_robot_lags() -> None:
    cfg = AssemblyConfig()
    params = OperatorParams.sample(3)
    fast = SimulatedOperator(params, cfg)
    slow = SimulatedOperator(params, cfg)
    fast.reset(fast._x0, np.random.default_rng(5))
    slow.reset(slow._x0, np.random.default_rng(5))
    _, f_fast, _ = _drive(fast, 1.2, 100)
    _, f_slow, _ = _drive(slow, 0.4, 100)
    assert f_slow[60:100, 0].mean() > f_fast[60:100, 0].mean() + 2.0


def test_pulls_back_when_robot_overshoots() -> None:
    cfg = AssemblyConfig()
    op = SimulatedOperator(OperatorParams.sample(0), cfg)
    op.reset(op._x0, np.random.default_rng(0))
    x = op._x0.copy()
    for _ in range(10):
        op.step(x, np.zeros(3))
    # the robot jumps 3 cm ahead of the plan along +X
    ahead = x + np.array([0.03, 0.0, 0.0])
    f = [op.step(ahead, np.array([0.02, 0.0, 0.0])).force_n[0] for _ in range(12)]
    assert min(f[op.delay_cycles + 1 :]) < 0.0


def test_reaction_delay_quantised_to_cycles() -> None:
    cfg = AssemblyConfig()
    p = OperatorParams(reaction_delay_s=0.2)
    op = SimulatedOperator(p, cfg)
    assert op.delay_cycles == 4
    with pytest.raises(ValueError, match="mode"):
        SimulatedOperator(p, cfg, mode="x")


def test_close_range_vision_reduces_perception_error() -> None:
    cfg = AssemblyConfig()
    p = OperatorParams(perception_error_m=(0.004, -0.003), visual_residual_m=0.0005)
    op = SimulatedOperator(p, cfg)
    op.reset(np.array([0.0, 0.0, 0.004]), np.random.default_rng(0))
    e0 = np.hypot(*op.perceived_hole_m[:2])
    for _ in range(100):
        op.step(np.array([0.0, 0.0, 0.004]), np.zeros(3))
    e1 = np.hypot(*op.perceived_hole_m[:2])
    assert e0 == pytest.approx(0.005) and e1 == pytest.approx(0.0005, rel=0.05)


def test_rim_contact_cue_points_to_the_hole() -> None:
    cfg = AssemblyConfig()
    p = OperatorParams(perception_error_m=(0.004, 0.0), visual_residual_m=0.004)
    op = SimulatedOperator(p, cfg)
    x = np.array([0.003, 0.0, 0.001])
    op.reset(x, np.random.default_rng(0))
    rim = np.array([-3.0, 0.0, 5.0])  # rim pushes the peg up and towards -X (the hole axis)
    for _ in range(op.delay_cycles + 2):
        op.step(x, np.zeros(3), rim)
    assert op.perceived_hole_m[0] < 0.003 - 0.001

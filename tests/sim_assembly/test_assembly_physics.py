"""Physics of the peg-in-hole world: config refusals, contact force, insertion, ramming."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.assembly import AssemblyConfig, AssemblyPhysics, assembly_error_mm


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"peg_diameter_m": 0.012}, "hole_diameter_m"),
        ({"hole_diameter_m": 0.00998}, "clearance"),
        ({"control_cycle_s": 0.051}, "whole multiple"),
        ({"control_cycle_s": 0.001}, "whole multiple"),
        ({"physics_dt_s": 0.005}, "physics_dt_s"),
        ({"v_max_m_s": 0.0}, "v_max_m_s"),
        ({"v_max_m_s": -0.01}, "v_max_m_s"),
        ({"hole_depth_m": 0.015}, "hole_depth_m"),
        ({"success_depth_m": 0.03}, "success_depth_m"),
        ({"contact_timeconst_s": 0.001}, "contact_timeconst_s"),
        ({"time_limit_s": 0.0}, "time_limit_s"),
        ({"f_stop_n": 0.0}, "f_stop_n"),
        ({"accel_limit_m_s2": 0.0}, "accel_limit_m_s2"),
    ],
)
def test_config_refuses(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AssemblyConfig(**kwargs)


def test_config_defaults_and_roundtrip() -> None:
    c = AssemblyConfig()
    assert c.n_substeps == 25
    assert c.max_cycles == 600
    assert c.clearance_m == pytest.approx(0.000525)
    assert AssemblyConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="unknown"):
        AssemblyConfig.from_dict({"bogus": 1})
    assert AssemblyConfig(control_cycle_s=0.01).n_substeps == 5


def test_start_pose_and_named_quantities() -> None:
    p = AssemblyPhysics()
    np.testing.assert_allclose(p.position_m(), [-0.3, -0.2, 0.04])
    np.testing.assert_allclose(p.peg_tip_to_hole_m(), [0.3, 0.2, -0.04])
    assert p.insertion_depth_m() == 0.0
    assert p.contact_force_n() == 0.0
    assert assembly_error_mm(p.position_m()) == pytest.approx(1e3 * np.hypot(0.3, 0.2))


def test_commanded_differs_from_achieved_then_tracks() -> None:
    p = AssemblyPhysics()
    r = p.step_cycle(np.array([0.02, 0.0, 0.0]))
    # acceleration limit and servo bandwidth: the first cycle does not reach the command
    assert 0.0 < r.velocity_mean_m_s[0] < 0.015
    for _ in range(20):
        r = p.step_cycle(np.array([0.02, 0.0, 0.0]))
    assert r.velocity_mean_m_s[0] == pytest.approx(0.02, rel=1e-3)
    assert abs(r.velocity_mean_m_s[1]) < 1e-9


def test_contact_force_when_pushing_on_fixture_top() -> None:
    p = AssemblyPhysics()
    p.reset(np.array([0.03, 0.03, 0.001]))  # over the solid plate, 1 mm above it
    forces = []
    for _ in range(25):
        forces.append(p.step_cycle(np.array([0.0, 0.0, -0.002])).contact_force_max_n)
    assert forces[-1] > 1.0
    assert p.contact_force_vector_n()[2] > 0.5  # the fixture pushes the peg up
    assert p.position_m()[2] > -0.0005  # it does not go through
    assert p.insertion_depth_m() == 0.0


def test_straight_line_controller_inserts() -> None:
    cfg = AssemblyConfig()
    p = AssemblyPhysics(cfg)
    p.reset(np.array([-0.02, 0.01, 0.01]))  # short start keeps the test fast
    inserted = False
    for _ in range(200):
        pos = p.position_m()
        lat = -pos[:2]
        v = np.zeros(3)
        v[:2] = np.clip(2.0 * lat, -0.02, 0.02)
        if np.hypot(*lat) < 0.0003:
            v[2] = -0.008
        r = p.step_cycle(v)
        assert r.contact_force_max_n < cfg.f_stop_n
        if p.insertion_depth_m() > cfg.success_depth_m:
            inserted = True
            break
    assert inserted
    assert assembly_error_mm(p.position_m()) < 0.6


def test_ramming_off_axis_exceeds_safety_limit() -> None:
    cfg = AssemblyConfig()
    p = AssemblyPhysics(cfg)
    p.reset(np.array([0.004, 0.0, 0.002]))  # 4 mm off the hole axis
    peak = 0.0
    for _ in range(40):
        peak = max(peak, p.step_cycle(np.array([0.0, 0.0, -0.02])).contact_force_max_n)
        if peak > cfg.f_stop_n:
            break
    assert peak > cfg.f_stop_n
    assert p.insertion_depth_m() < cfg.success_depth_m


def test_hold_freezes_the_servo() -> None:
    p = AssemblyPhysics()
    for _ in range(10):
        p.step_cycle(np.array([0.02, 0.02, 0.0]))
    p.hold()
    x0 = p.position_m()
    for _ in range(10):
        p.step_cycle(np.zeros(3))
    assert np.linalg.norm(p.position_m() - x0) < 0.002
    assert np.linalg.norm(p.velocity_m_s()) < 1e-4


def test_control_cycle_length_does_not_change_the_motion() -> None:
    """The same held command gives the same trajectory whether cycles are 10 ms or 50 ms."""
    out = []
    for cycle in (0.01, 0.05):
        p = AssemblyPhysics(AssemblyConfig(control_cycle_s=cycle))
        for _ in range(int(round(1.0 / cycle))):
            p.step_cycle(np.array([0.01, -0.005, 0.002]))
        assert p.time_s == pytest.approx(1.0)
        out.append(p.position_m())
    np.testing.assert_allclose(out[0], out[1], atol=2e-5)

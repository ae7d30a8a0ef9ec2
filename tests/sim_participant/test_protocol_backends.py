"""The free-guiding protocol, the admittance robot and the backend registry."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.sim.participant import ParticipantConfig, available_arms, make_arm, register_arm
from myocollab.sim.participant.base import ArmModel
from myocollab.sim.participant.light_arm import LightArm, make_light_arm
from myocollab.sim.participant.protocol import AdmittanceRobot, FreeGuidingProtocol, min_jerk


def test_min_jerk_endpoints_and_midpoint() -> None:
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    assert min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0


def test_protocol_forces_vary_in_size_and_direction_within_limits() -> None:
    cfg = ParticipantConfig()
    proto = FreeGuidingProtocol(cfg, np.random.default_rng(0))
    center = np.asarray(cfg.workspace_center_m)
    forces = np.array([proto.demand(k * 0.01, center) for k in range(12000)])  # 2 minutes
    mag = np.linalg.norm(forces, axis=1)
    assert mag.max() < cfg.force_max_n * 1.35 and mag.max() > 25
    assert np.percentile(mag, 10) < 5
    # All three axes are used in both directions.
    assert np.all(forces.max(axis=0) > 15) and np.all(forces.min(axis=0) < -15)
    # Smooth: no jumps larger than a few N per 10 ms.
    assert np.abs(np.diff(forces, axis=0)).max() < 4.0


def test_admittance_robot_clamps_speed_and_stops_at_the_walls() -> None:
    cfg = ParticipantConfig()
    robot = AdmittanceRobot(cfg)
    c = np.asarray(cfg.workspace_center_m)
    new = robot.move(c, np.array([15.0, 1000.0, -np.inf]), 0.1)
    np.testing.assert_allclose(new, c)  # a non-finite force commands nothing
    new = robot.move(c, np.array([15.0, 1000.0, -3.0]), 0.1)
    np.testing.assert_allclose(new - c, [0.1 * 15 / 1500, 0.1 * 0.02, -0.1 * 3 / 1500])
    edge = c + np.asarray(cfg.workspace_half_extent_m)
    np.testing.assert_allclose(robot.move(edge, np.array([30.0, 30.0, 30.0]), 0.1), edge)
    back = robot.move(edge, np.array([-30.0, 0.0, 0.0]), 0.1)
    assert back[0] < edge[0]


def test_registry_builds_light_and_accepts_new_backends() -> None:
    assert "light" in available_arms() and "myoarm" in available_arms()
    arm = make_arm("light", np.random.default_rng(0))
    assert isinstance(arm, LightArm) and isinstance(arm, ArmModel)
    register_arm("light_copy_for_test", make_light_arm)
    assert isinstance(make_arm("light_copy_for_test", np.random.default_rng(0)), LightArm)
    with pytest.raises(ValueError, match="unknown arm backend"):
        make_arm("nope", np.random.default_rng(0))
    register_arm("broken_for_test", lambda rng: object())  # type: ignore[arg-type,return-value]
    with pytest.raises(TypeError, match="ArmModel"):
        make_arm("broken_for_test", np.random.default_rng(0))
    with pytest.raises(ValueError, match="name"):
        register_arm("", make_light_arm)


def test_all_config_fields_are_validated_by_name() -> None:
    cases = {
        "share_rate_hz": {"share_rate_hz": 0.0},
        "rest_probability": {"rest_probability": 1.0},
        "ramp_s": {"ramp_s": (0.0, 1.0)},
        "wobble_fraction": {"wobble_fraction": -0.1},
        "v_max_m_s": {"v_max_m_s": 0.0},
        "workspace_center_m": {"workspace_center_m": (0.5, float("nan"), 0.3)},
        "mains_hz": {"mains_hz": 0.0},
    }
    for field, kwargs in cases.items():
        with pytest.raises(ValueError, match=field):
            ParticipantConfig(**kwargs)
    assert ParticipantConfig().samples_per_solve(2000.0) == 20


def test_neuromuscular_params_are_validated_by_name() -> None:
    from dataclasses import replace

    from myocollab.sim.participant import NeuromuscularParams

    good = NeuromuscularParams.sample(np.random.default_rng(0), n_muscles=15, n_channels=6)
    assert good.a_min.shape == (15,) and good.electrode_posture_gain.shape == (6, 4)
    cases = {
        "a_min": {"a_min": np.full(15, 0.5)},
        "emg_shape": {"emg_shape": np.full(15, 0.5)},
        "tau_act_s": {"tau_act_s": 0.0},
        "emd_s": {"emd_s": -0.01},
        "cocontraction": {"cocontraction": 0.9},
        "electrode_posture_gain": {"electrode_posture_gain": np.zeros((6, 3))},
        "electrode_gain_mv": {"electrode_gain_mv": np.array([np.inf] * 6)},
    }
    for field, kwargs in cases.items():
        with pytest.raises(ValueError, match=field):
            replace(good, **kwargs)
    other = NeuromuscularParams.sample(np.random.default_rng(1), n_muscles=15, n_channels=6)
    assert other.cocontraction != good.cocontraction

"""The light 4-DoF arm: kinematics, Jacobian, gravity, moment arms, strength, sampling."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.config import MUSCLE_NAMES
from myocollab.sim.participant.base import (
    R_BASE_FROM_THORAX,
    SHOULDER_IN_BASE_M,
    WORKSPACE_CENTER_M,
    WORKSPACE_HALF_EXTENT_M,
    ArmModel,
)
from myocollab.sim.participant.light_arm import (
    DEG,
    LIGHT_MUSCLE_NAMES,
    Q_LIMITS,
    Q_NEUTRAL,
    ArmParams,
    LightArm,
)

ARMS = [LightArm(ArmParams())] + [LightArm(ArmParams.sample(np.random.default_rng(s))) for s in range(5)]


def _random_postures(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([20.0, -10.0, -20.0, -30.0]) * DEG
    hi = np.array([140.0, 60.0, 100.0, 70.0]) * DEG
    return rng.uniform(lo, hi, (n, 4))


def _box_points() -> np.ndarray:
    c = np.asarray(WORKSPACE_CENTER_M)
    h = np.asarray(WORKSPACE_HALF_EXTENT_M)
    grid = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).reshape(3, -1).T
    return c + grid * h


def test_light_arm_implements_protocol() -> None:
    arm = ARMS[0]
    assert isinstance(arm, ArmModel)
    assert arm.recorded_muscles == MUSCLE_NAMES
    assert arm.muscle_names[:6] == MUSCLE_NAMES and len(arm.muscle_names) > 6


def test_hanging_arm_points_straight_down_below_the_shoulder() -> None:
    arm = ARMS[0]
    p = arm.params
    hand = arm.hand_position(np.zeros(4))
    np.testing.assert_allclose(hand, np.asarray(SHOULDER_IN_BASE_M) + [0, 0, -(p.upper_arm_m + p.forearm_m)], atol=1e-12)
    # Elbow at 90 deg: forearm points forward = -x in the base frame (the person faces the robot).
    hand90 = arm.hand_position(np.array([np.pi / 2, 0, 0, 0]))
    np.testing.assert_allclose(
        hand90, np.asarray(SHOULDER_IN_BASE_M) + [-p.forearm_m, 0, -p.upper_arm_m], atol=1e-12
    )
    # Shoulder flexion 90 deg with a straight arm: hand in front at shoulder height.
    hand_flex = arm.hand_position(np.array([0, 0, np.pi / 2, 0]))
    np.testing.assert_allclose(hand_flex, np.asarray(SHOULDER_IN_BASE_M) + [-(p.upper_arm_m + p.forearm_m), 0, 0], atol=1e-12)
    # Abduction moves the hand laterally: to the person's right = +y of the base frame.
    hand_abd = arm.hand_position(np.array([0, np.pi / 2, 0, 0]))
    np.testing.assert_allclose(hand_abd, np.asarray(SHOULDER_IN_BASE_M) + [0, p.upper_arm_m + p.forearm_m, 0], atol=1e-12)
    assert np.allclose(R_BASE_FROM_THORAX, np.diag([-1.0, -1.0, 1.0]))


@pytest.mark.parametrize("arm", ARMS[:3])
def test_jacobian_matches_finite_differences(arm: LightArm) -> None:
    eps = 1e-6
    for q in _random_postures(20):
        jac = arm.jacobian(q)
        fd = np.column_stack(
            [(arm.hand_position(q + eps * e) - arm.hand_position(q - eps * e)) / (2 * eps) for e in np.eye(4)]
        )
        np.testing.assert_allclose(jac, fd, atol=1e-8)
        np.testing.assert_allclose(arm.posture_terms(q)[0], jac, atol=1e-15)


@pytest.mark.parametrize("arm", ARMS[:3])
def test_gravity_torque_is_gradient_of_potential_energy(arm: LightArm) -> None:
    p = arm.params

    def potential(q: np.ndarray) -> float:
        elbow = arm.elbow_position(q)
        hand = arm.hand_position(q)
        z_u = SHOULDER_IN_BASE_M[2] + (elbow[2] - SHOULDER_IN_BASE_M[2]) * p.upper_arm_com_m / p.upper_arm_m
        z_f = elbow[2] + (hand[2] - elbow[2]) * p.forearm_com_m / p.forearm_m
        return 9.81 * (p.upper_arm_kg * z_u + p.forearm_hand_kg * z_f)

    eps = 1e-6
    for q in _random_postures(10, seed=1):
        fd = np.array([(potential(q + eps * e) - potential(q - eps * e)) / (2 * eps) for e in np.eye(4)])
        np.testing.assert_allclose(arm.gravity_torque(q), fd, atol=1e-6)
    # Hand-computed case: arm flexed 90 deg, straight: flexion torque = g * sum(m * horizontal lever).
    q = np.array([0.0, 0.0, np.pi / 2, 0.0])
    expected = 9.81 * (p.upper_arm_kg * p.upper_arm_com_m + p.forearm_hand_kg * (p.upper_arm_m + p.forearm_com_m))
    assert arm.gravity_torque(q)[2] == pytest.approx(expected, rel=1e-12)
    assert np.allclose(arm.gravity_torque(np.zeros(4)), 0.0, atol=1e-12)


@pytest.mark.parametrize("arm", ARMS)
def test_inverse_kinematics_reaches_the_whole_workspace_with_physiological_angles(arm: LightArm) -> None:
    q_prev = None
    for target in _box_points():
        q = arm.inverse_kinematics(target, q_prev)
        np.testing.assert_allclose(arm.hand_position(q), target, atol=1e-9)
        assert np.all(q >= Q_LIMITS[:, 0]) and np.all(q <= Q_LIMITS[:, 1])
        assert 30 * DEG < q[0] < 145 * DEG  # elbow neither locked straight nor fully flexed
        q_prev = q


def test_inverse_kinematics_projects_unreachable_targets_and_rejects_bad_input() -> None:
    arm = ARMS[0]
    far = np.asarray(SHOULDER_IN_BASE_M) + [-2.0, 0.0, 0.0]
    q = arm.inverse_kinematics(far)
    hand = arm.hand_position(q)
    reach = arm.params.upper_arm_m + arm.params.forearm_m
    assert np.linalg.norm(hand - SHOULDER_IN_BASE_M) == pytest.approx(0.995 * reach, rel=1e-9)
    assert hand[0] < SHOULDER_IN_BASE_M[0]  # still pointing towards the target
    with pytest.raises(ValueError, match="hand_pos_m"):
        arm.inverse_kinematics(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        arm.jacobian(np.zeros(3))


def test_moment_arm_signs_follow_anatomy() -> None:
    idx = {n: i for i, n in enumerate(LIGHT_MUSCLE_NAMES)}
    elbow, abd, flex, rot = 0, 1, 2, 3
    for arm in ARMS:
        for target in _box_points():
            r = arm.moment_arms(arm.inverse_kinematics(target))
            assert r.shape == (4, len(LIGHT_MUSCLE_NAMES))
            for m in ("biceps", "brachialis", "brachioradialis"):
                assert r[elbow, idx[m]] > 0.005, m  # elbow flexors
            assert r[elbow, idx["triceps"]] < -0.01  # elbow extensor
            assert r[flex, idx["deltoid_anterior"]] > 0  # shoulder flexor
            assert r[flex, idx["deltoid_posterior"]] < 0  # shoulder extensor
            assert r[flex, idx["latissimus_dorsi"]] < 0
            assert r[abd, idx["deltoid_middle"]] > 0.01  # abductor
            assert r[abd, idx["supraspinatus"]] > 0
            assert r[abd, idx["pectoralis_major"]] < 0  # adductor
            assert r[rot, idx["pectoralis_major"]] > 0  # internal rotator
            assert r[rot, idx["subscapularis"]] > 0
            assert r[rot, idx["infraspinatus"]] < 0  # external rotator
            for m in ("deltoid_anterior", "deltoid_posterior", "pectoralis_major", "infraspinatus"):
                assert r[elbow, idx[m]] == 0.0  # shoulder muscles do not cross the elbow


def test_biceps_leverage_peaks_at_mid_flexion() -> None:
    arm = ARMS[0]
    angles = np.linspace(0, 150, 151) * DEG
    r_bic = np.array([arm.moment_arms(np.array([a, *Q_NEUTRAL[1:]]))[0, 0] for a in angles])
    peak = angles[int(np.argmax(r_bic))] / DEG
    assert 85 <= peak <= 105  # Murray et al. 1995
    assert r_bic[0] == pytest.approx(0.020) and r_bic.max() == pytest.approx(0.042, abs=1e-4)


def test_force_length_and_passive_forces_are_bounded_and_posture_dependent() -> None:
    arm = ARMS[1]
    for q in _random_postures(10, seed=2):
        fa = arm.max_active_force(q)
        fp = arm.passive_force(q)
        assert np.all(fa > 0) and np.all(fa <= arm.params.fmax_n + 1e-9)
        assert np.all(fp >= 0)
    # Biceps shortens with elbow flexion, so it is weaker at full flexion than at extension.
    q_ext = np.array([10 * DEG, *Q_NEUTRAL[1:]])
    q_flex = np.array([145 * DEG, *Q_NEUTRAL[1:]])
    lt_ext = arm.normalized_fiber_length(q_ext)[0]
    lt_flex = arm.normalized_fiber_length(q_flex)[0]
    assert lt_flex < lt_ext
    terms = arm.posture_terms(q_ext)
    np.testing.assert_allclose(terms[2], arm.max_active_force(q_ext))
    np.testing.assert_allclose(terms[3], arm.passive_force(q_ext))
    np.testing.assert_allclose(terms[4], arm.gravity_torque(q_ext))
    np.testing.assert_allclose(terms[1], arm.moment_arms(q_ext))


def test_crosstalk_has_unit_diagonal_and_small_neighbours() -> None:
    x = ARMS[2].crosstalk()
    assert x.shape == (6, len(LIGHT_MUSCLE_NAMES))
    np.testing.assert_allclose(x[:, :6].diagonal(), 1.0)
    off = x.copy()
    off[np.arange(6), np.arange(6)] = 0.0
    assert off.max() < 0.3 and off.sum() > 0


def test_sampled_participants_differ_and_repeat() -> None:
    a = ArmParams.sample(np.random.default_rng(7))
    b = ArmParams.sample(np.random.default_rng(7))
    c = ArmParams.sample(np.random.default_rng(8))
    assert a.height_m == b.height_m and np.array_equal(a.fmax_n, b.fmax_n) and np.array_equal(a.crosstalk, b.crosstalk)
    assert a.height_m != c.height_m and not np.array_equal(a.fmax_n, c.fmax_n)
    assert not np.array_equal(a.shoulder_arm_m, c.shoulder_arm_m)
    heights = [ArmParams.sample(np.random.default_rng(s)).height_m for s in range(30)]
    assert 1.58 <= min(heights) and max(heights) <= 1.95 and np.std(heights) > 0.03


def test_arm_params_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="upper_arm_m"):
        ArmParams(upper_arm_m=-0.3)
    with pytest.raises(ValueError, match="fmax_n"):
        ArmParams(fmax_n=np.ones(3))
    with pytest.raises(ValueError, match="crosstalk"):
        ArmParams(crosstalk=np.full((6, len(LIGHT_MUSCLE_NAMES)), np.nan))

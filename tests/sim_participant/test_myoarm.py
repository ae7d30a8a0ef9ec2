"""The myoArm backend: MuJoCo-derived biomechanics checked against MuJoCo itself and anatomy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from myocollab.config import MUSCLE_NAMES
from myocollab.sim.participant.base import WORKSPACE_CENTER_M, WORKSPACE_HALF_EXTENT_M, ArmModel
from myocollab.sim.participant.myoarm import (
    MYOARM_MUSCLES,
    MYOARM_RECORDED,
    NOMINAL_Q_MODEL,
    MyoArm,
    MyoArmParams,
)

#: Postures inside the comfortable box in model coordinates (elbow_flexion, elv_angle,
#: shoulder_elv, shoulder_rot), rad; the tests convert them to recording angles.
POSTURES_MODEL = [
    NOMINAL_Q_MODEL.copy(),
    np.array([1.2, 1.5, 0.9, 0.2]),
    np.array([1.9, 1.1, 0.5, -0.3]),
]
IDS = ["nominal", "high", "flexed"]


@pytest.fixture(scope="module")
def arm() -> MyoArm:
    return MyoArm(None)


@pytest.fixture(scope="module")
def postures(arm: MyoArm) -> list[np.ndarray]:
    return [arm.from_model_coordinates(qm) for qm in POSTURES_MODEL]


def idx(name: str) -> int:
    return MYOARM_MUSCLES.index(name)


def test_satisfies_protocol_and_shapes(arm: MyoArm) -> None:
    assert isinstance(arm, ArmModel)
    q = arm.nominal_q
    M = len(arm.muscle_names)
    assert 20 <= M <= 30
    assert arm.recorded_muscles == MUSCLE_NAMES  # electrode names, as the participant core expects
    assert arm.recorded_model_muscles == MYOARM_RECORDED
    assert arm.moment_arms(q).shape == (4, M)
    assert arm.max_active_force(q).shape == (M,)
    assert arm.passive_force(q).shape == (M,)
    assert arm.gravity_torque(q).shape == (4,)
    assert arm.jacobian(q).shape == (3, 4)
    assert arm.hand_position(q).shape == (3,)
    X = arm.crosstalk()
    assert X.shape == (6, M)
    for c, name in enumerate(MYOARM_RECORDED):
        assert X[c, idx(name)] == 1.0
        assert np.count_nonzero(X[c]) >= 3  # the recorded muscle and at least two neighbours
    assert np.all(X >= 0)


def test_nominal_posture_is_at_the_shared_workspace_centre(arm: MyoArm) -> None:
    np.testing.assert_allclose(arm.hand_position(arm.nominal_q), WORKSPACE_CENTER_M, atol=1e-9)


@pytest.mark.parametrize("k", range(3), ids=IDS)
def test_moment_arm_signs_follow_anatomy(arm: MyoArm, postures: list[np.ndarray], k: int) -> None:
    R = arm.moment_arms(postures[k])
    elbow, abd, flex, rot = 0, 1, 2, 3
    for flexor in ("BIClong", "BICshort", "BRA", "BRD"):
        assert R[elbow, idx(flexor)] > 0.01, flexor  # > 10 mm elbow flexion moment arm
    for extensor in ("TRIlong", "TRIlat", "TRImed", "ANC"):
        assert R[elbow, idx(extensor)] < -0.005, extensor
    for mono in ("TRIlat", "TRImed", "ANC", "BRA", "BRD"):
        np.testing.assert_allclose(R[1:, idx(mono)], 0.0, atol=1e-9)  # cross the elbow only
    assert R[flex, idx("DELT1")] > 0.01  # anterior deltoid flexes the shoulder
    assert R[flex, idx("DELT3")] < -0.005  # posterior deltoid extends it
    for extensor in ("LAT2", "TMAJ"):
        assert R[flex, idx(extensor)] < -0.01, extensor
    # (MoBL's DELT2 has almost no abduction leverage below ~30 deg of elevation, so only SUPSP)
    assert R[abd, idx("SUPSP")] > 0.01
    for adductor in ("PECM3", "LAT2", "TMAJ"):
        assert R[abd, idx(adductor)] < -0.005, adductor
    for internal in ("SUBSC", "PECM1"):
        assert R[rot, idx(internal)] > 0.01, internal  # + axial rotation is internal
    for external in ("INFSP", "TMIN"):
        assert R[rot, idx(external)] < -0.01, external


@pytest.mark.parametrize("k", range(3), ids=IDS)
def test_moment_arms_equal_minus_length_gradient(arm: MyoArm, postures: list[np.ndarray], k: int) -> None:
    q = postures[k]
    """Virtual work through the girdle coupling: R = -dL/dq (finite differences of MuJoCo lengths)."""
    R = arm.moment_arms(q)
    eps = 1e-4
    dL = np.stack(
        [(arm.muscle_lengths(q + eps * e) - arm.muscle_lengths(q - eps * e)) / (2 * eps) for e in np.eye(4)]
    )
    np.testing.assert_allclose(R, -dL, atol=2e-6)


@pytest.mark.parametrize("k", range(3), ids=IDS)
def test_jacobian_matches_finite_differences(arm: MyoArm, postures: list[np.ndarray], k: int) -> None:
    q = postures[k]
    eps = 1e-4  # Newton solves the angle map to 1e-9 rad: keep FD steps well above it
    Jfd = np.stack(
        [(arm.hand_position(q + eps * e) - arm.hand_position(q - eps * e)) / (2 * eps) for e in np.eye(4)], axis=1
    )
    np.testing.assert_allclose(arm.jacobian(q), Jfd, atol=2e-6)


def _potential_energy(arm: MyoArm, q: np.ndarray) -> float:
    m, d = arm.mujoco_state(q)
    g = -m.opt.gravity[2]
    return float(g * np.sum(m.body_mass * d.xipos[:, 2]))


@pytest.mark.parametrize("k", range(3), ids=IDS)
def test_gravity_torque_is_gradient_of_potential_energy(arm: MyoArm, postures: list[np.ndarray], k: int) -> None:
    q = postures[k]
    eps = 1e-4
    dV = np.array(
        [(_potential_energy(arm, q + eps * e) - _potential_energy(arm, q - eps * e)) / (2 * eps) for e in np.eye(4)]
    )
    np.testing.assert_allclose(arm.gravity_torque(q), dV, atol=1e-5, rtol=1e-6)
    g = arm.gravity_torque(q)
    assert g[0] > 0.5  # holding the forearm up needs flexion torque
    assert g[2] > 2.0  # holding the arm elevated needs elevation torque


def test_forces_are_physiological(arm: MyoArm) -> None:
    fa = arm.max_active_force(arm.nominal_q)
    fp = arm.passive_force(arm.nominal_q)
    assert np.all(fa >= 0) and np.all(fp >= 0)
    assert fa[idx("BIClong")] > 200 and fa[idx("TRIlong")] > 300 and fa[idx("DELT1")] > 300
    # triceps is stretched by elbow flexion: passive force grows
    q_ext, q_flex = arm.nominal_q.copy(), arm.nominal_q.copy()
    q_ext[0], q_flex[0] = 0.5, 2.2
    i = idx("TRIlong")
    assert arm.passive_force(q_flex)[i] > arm.passive_force(q_ext)[i]


def test_pruned_model_equals_full_model() -> None:
    """Dropping the forearm/hand muscles changes none of the quantities of the kept ones."""
    from myocollab.sim.participant import myoarm

    full = myoarm._Evaluator(prune=False)
    pruned = myoarm._Evaluator(prune=True)
    for qm in POSTURES_MODEL:
        q = pruned.rec_from_model(qm)
        a, b = full.evaluate(q), pruned.evaluate(q)
        for field in ("hand_m", "jacobian", "moment_arms", "max_active_n", "passive_n", "gravity_nm"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=1e-9, err_msg=field)


def _share(arm: MyoArm, q: np.ndarray, force: np.ndarray, lam: float = 1e-3) -> np.ndarray:
    """Standalone bounded least squares with a co-contraction (activation norm) penalty."""
    R, fa, fp = arm.moment_arms(q), arm.max_active_force(q), arm.passive_force(q)
    tau = arm.gravity_torque(q) + arm.jacobian(q).T @ force - R @ fp
    M = len(fa)
    A = np.vstack([R * fa, np.sqrt(lam) * np.eye(M)])
    b = np.concatenate([tau, np.zeros(M)])
    return lsq_linear(A, b, bounds=(0.0, 1.0)).x


@pytest.mark.parametrize("axis,sign", list(itertools.product(range(3), (1.0, -1.0))))
def test_torque_balance_of_solved_activations(arm: MyoArm, axis: int, sign: float) -> None:
    q = arm.nominal_q
    F = np.zeros(3)
    F[axis] = 40.0 * sign
    a = _share(arm, q, F, lam=1e-6)
    R, fa, fp = arm.moment_arms(q), arm.max_active_force(q), arm.passive_force(q)
    tau = R @ (a * fa + fp)
    np.testing.assert_allclose(tau, arm.gravity_torque(q) + arm.jacobian(q).T @ F, atol=1e-3)
    # Eq. 3 back from the activations
    np.testing.assert_allclose(arm.hand_force(q, a), F, atol=0.05)
    # strong model: 40 N needs well under full activation
    assert 0.02 < a.max() < 0.8


def test_forty_newtons_feasible_over_the_workspace(arm: MyoArm) -> None:
    c, h = np.asarray(WORKSPACE_CENTER_M), np.asarray(WORKSPACE_HALF_EXTENT_M)
    for corner in itertools.product((-1.0, 1.0), repeat=3):
        q = arm.inverse_kinematics(c + h * np.asarray(corner))
        for axis, sign in itertools.product(range(3), (1.0, -1.0)):
            F = np.zeros(3)
            F[axis] = 40.0 * sign
            a = _share(arm, q, F, lam=1e-6)
            np.testing.assert_allclose(arm.hand_force(q, a), F, atol=0.1, err_msg=f"{corner} {F}")
            assert a.max() < 0.95


def test_inverse_kinematics_round_trip(arm: MyoArm) -> None:
    c, h = np.asarray(WORKSPACE_CENTER_M), np.asarray(WORKSPACE_HALF_EXTENT_M)
    rng = np.random.default_rng(3)
    for _ in range(10):
        target = c + h * rng.uniform(-1, 1, size=3)
        q = arm.inverse_kinematics(target)
        np.testing.assert_allclose(arm.hand_position(q), target, atol=2e-4)
        q2 = arm.inverse_kinematics(target, q0=q)
        np.testing.assert_allclose(q2, q, atol=1e-6)  # already there: stays


def test_inverse_kinematics_unreachable_gives_nearest(arm: MyoArm) -> None:
    far = arm.shoulder_base_m + np.array([-1.5, 0.0, 0.0])  # 1.5 m in front of the shoulder
    q = arm.inverse_kinematics(far)
    reached = arm.hand_position(q)
    assert np.linalg.norm(reached - far) > 0.8
    # closest point: the arm points (nearly) straight at the target
    assert np.linalg.norm(reached - far) < np.linalg.norm(arm.hand_position(arm.nominal_q) - far)
    with pytest.raises(ValueError, match="cannot reach"):
        arm.inverse_kinematics(far, strict=True)
    with pytest.raises(ValueError, match="hand_pos_m"):
        arm.inverse_kinematics(np.array([np.nan, 0.0, 0.0]))


def test_bad_inputs_have_clear_messages(arm: MyoArm) -> None:
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        arm.moment_arms(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        arm.jacobian(np.array([np.inf, 0, 0, 0]))
    with pytest.raises(ValueError, match="activation"):
        arm.hand_force(arm.nominal_q, np.zeros(3))
    with pytest.raises(TypeError, match="Generator"):
        MyoArm(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="strength"):
        MyoArmParams(strength=(1.0,))
    with pytest.raises(ValueError, match="strength"):
        MyoArmParams(strength=(-1.0,) * len(MYOARM_MUSCLES))
    with pytest.raises(ValueError, match="crosstalk_scale"):
        MyoArmParams(crosstalk_scale=(1.0,))
    with pytest.raises(ValueError, match="cache_size"):
        MyoArmParams(cache_size=0)
    with pytest.raises(ValueError, match="posture_resolution_rad"):
        MyoArmParams(posture_resolution_rad=-1.0)


def test_same_seed_same_participant_other_seed_differs() -> None:
    a = MyoArm(np.random.default_rng(11))
    b = MyoArm(np.random.default_rng(11))
    c = MyoArm(np.random.default_rng(12))
    assert a.params == b.params
    q = a.nominal_q
    np.testing.assert_array_equal(a.max_active_force(q), b.max_active_force(q))
    np.testing.assert_array_equal(a.crosstalk(), b.crosstalk())
    assert not np.allclose(a.max_active_force(q), c.max_active_force(q))
    assert not np.allclose(a.crosstalk(), c.crosstalk())
    # geometry is the person's skeleton model: identical for all participants
    np.testing.assert_array_equal(a.moment_arms(q), c.moment_arms(q))


def test_strength_scales_active_and_passive_force() -> None:
    s = np.linspace(0.5, 1.5, len(MYOARM_MUSCLES))
    base = MyoArm(None)
    strong = MyoArm(MyoArmParams(strength=tuple(s)))
    q = base.from_model_coordinates(np.array([1.0, 1.2, 0.4, 0.3]))  # some passive force
    np.testing.assert_allclose(strong.max_active_force(q), s * base.max_active_force(q))
    np.testing.assert_allclose(strong.passive_force(q), s * base.passive_force(q))
    assert base.passive_force(q).max() > 10.0


def test_cache_reuses_evaluations() -> None:
    arm = MyoArm(MyoArmParams(posture_resolution_rad=1e-3))
    n0 = arm.n_evaluations
    for k in range(20):
        q = np.round(arm.nominal_q / 1e-3) * 1e-3 + 1e-5 * k  # all inside one 1e-3 rad cell
        arm.moment_arms(q)
        arm.max_active_force(q)
        arm.gravity_torque(q)
        arm.jacobian(q)
    assert arm.n_evaluations - n0 == 1


def test_registered_as_backend() -> None:
    backends = pytest.importorskip("myocollab.sim.participant.backends")
    arm = backends.make_arm("myoarm", np.random.default_rng(0))
    assert isinstance(arm, MyoArm)


# --------------------------------------------------------------------------- integration
def test_session_through_participant_passes_validation() -> None:
    from myocollab.data.validate import validate_recording
    from myocollab.sim.participant import Participant

    for backend in ("light", "myoarm"):
        rec = Participant(5, arm=backend).simulate_session(2.0, 0)
        assert validate_recording(rec, source=backend) == []
        assert rec.emg.shape == (2000, 6) and rec.angles.shape == (2000, 4) and rec.force.shape == (2000, 3)
        assert rec.meta["arm"] == backend
        assert np.all(np.isfinite(rec.emg)) and np.max(np.abs(rec.force)) < 60.0


def test_myoarm_session_is_reproducible_and_varies_by_seed() -> None:
    from myocollab.sim.participant import Participant

    a = Participant(7, arm="myoarm").simulate_session(1.0, 2)
    b = Participant(7, arm="myoarm").simulate_session(1.0, 2)
    c = Participant(8, arm="myoarm").simulate_session(1.0, 2)
    assert a.equals(b)
    assert not np.allclose(a.emg, c.emg)


def test_stream_produces_the_intended_force_with_myoarm() -> None:
    """Sharing over the 23 muscles, activation dynamics and Eq. 3 give back the intended force."""
    from myocollab.sim.participant import Participant

    p = Participant(2, arm="myoarm")
    s = p.stream(0)
    centre = p.workspace_center_m
    for target in (np.array([20.0, 0.0, 0.0]), np.array([0.0, -15.0, 10.0])):
        produced = []
        for k in range(100):  # 1 s hold at 100 Hz sub-steps; average the last 0.5 s (motor noise)
            out = s.step(centre, target, 10)
            assert out.in_reach
            if k >= 50:
                produced.append(out.force_produced_n)
        np.testing.assert_allclose(np.mean(produced, axis=0), target, atol=2.5)
        assert np.max(out.activation) < 0.9


def test_angle_map_round_trip_and_singularity() -> None:
    arm = MyoArm(None)
    rng = np.random.default_rng(4)
    for _ in range(20):  # cold starts: each query far from the previous one
        q = np.radians([rng.uniform(20, 130), rng.uniform(-10, 40), rng.uniform(10, 90), rng.uniform(-30, 30)])
        qm = arm.to_model_coordinates(q)
        np.testing.assert_allclose(arm.from_model_coordinates(qm), q, atol=1e-8)
        assert qm[0] == q[0]  # the elbow is the elbow
    # near the hanging arm the map is strongly nonlinear: restarts still find it
    for q in (np.zeros(4), np.radians([90.0, 1.0, 1.0, 0.0]), np.radians([90.0, 3.0, 2.0, 10.0])):
        np.testing.assert_allclose(arm.from_model_coordinates(arm.to_model_coordinates(q)), q, atol=1e-8)
    # humerus across the front of the trunk: beyond MoBL's plane-of-elevation range
    with pytest.raises(ValueError, match="outside the model's ranges"):
        arm.moment_arms(np.radians([90.0, -5.0, 2.0, 10.0]))


def test_girdle_follows_the_model_equality_constraints(arm: MyoArm, postures: list[np.ndarray]) -> None:
    """The dependent joints we set satisfy MuJoCo's own joint-equality constraints."""
    import mujoco

    for q in postures:
        m, d = arm.mujoco_state(q)
        mujoco.mj_forward(m, d)
        eq_rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq_rows.sum() == m.neq
        np.testing.assert_allclose(d.efc_pos[eq_rows], 0.0, atol=1e-12)


def test_dropped_muscles_exert_no_torque_on_the_driven_joints() -> None:
    """The 40 forearm/hand muscles left out of M have no passive moment on the 4 driven joints."""
    import mujoco

    from myocollab.sim.participant import myoarm

    ev = myoarm._Evaluator(prune=False)
    m, d = ev.c.model, ev.data
    keep = set(MYOARM_MUSCLES)
    dropped = [i for i in range(m.nu) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) not in keep]
    assert len(dropped) == m.nu - len(MYOARM_MUSCLES) == 40
    lo, hi = myoarm.COMFORT_BOX_MODEL
    moment = np.zeros((m.nu, m.nv))
    for qm in np.random.default_rng(5).uniform(lo, hi, size=(30, 4)):
        C = ev.kin_model(qm)
        mujoco.mj_tendon(m, d)
        mujoco.mj_transmission(m, d)
        d.act[:] = 0.0
        d.actuator_velocity[:] = 0.0
        mujoco.mj_fwdActuation(m, d)
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        tau = C.T @ (moment[dropped].T @ d.actuator_force[dropped])
        np.testing.assert_allclose(tau, 0.0, atol=1e-9)

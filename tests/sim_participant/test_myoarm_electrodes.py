"""myoArm electrode sets: the paper's six (default) and the eight of ``"myoarm+bra+trilat"`` (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from myocollab.config import MUSCLE_NAMES
from myocollab.sim.participant import Participant, available_arms, make_arm
from myocollab.sim.participant.myoarm import (
    CROSSTALK_NEIGHBOURS,
    ELECTRODE_SETS,
    MYOARM_MUSCLES,
    MYOARM_RECORDED,
    MyoArm,
    MyoArmParams,
)

EIGHT = ("BIClong", "TRIlong", "DELT1", "DELT3", "PECM1", "INFSP", "BRA", "TRIlat")


def test_sets_and_channel_names() -> None:
    assert ELECTRODE_SETS["paper"] == MYOARM_RECORDED
    assert ELECTRODE_SETS["paper+bra+trilat"] == EIGHT
    assert "myoarm+bra+trilat" in available_arms()
    six = MyoArm(MyoArmParams())
    assert six.recorded_muscles == MUSCLE_NAMES and six.recorded_model_muscles == MYOARM_RECORDED
    eight = MyoArm(MyoArmParams(electrodes="paper+bra+trilat", crosstalk_scale=(1.0,) * 8))
    assert eight.recorded_muscles == (*MUSCLE_NAMES, "brachialis", "triceps_lateral")
    assert eight.recorded_model_muscles == EIGHT


def test_crosstalk_rows_follow_the_neighbour_table() -> None:
    scale = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 0.5)
    X = MyoArm(MyoArmParams(electrodes="paper+bra+trilat", crosstalk_scale=scale)).crosstalk()
    X6 = MyoArm(MyoArmParams()).crosstalk()
    assert X.shape == (8, len(MYOARM_MUSCLES))
    np.testing.assert_array_equal(X[:6], X6)  # the paper's rows are unchanged
    i = MYOARM_MUSCLES.index
    assert X[6, i("BRA")] == 1.0 and X[7, i("TRIlat")] == 1.0
    assert X[6, i("BIClong")] == pytest.approx(2.0 * 0.20)  # neighbour weight times its scale
    assert X[7, i("TRIlong")] == pytest.approx(0.5 * 0.25)
    for c, name in ((6, "BRA"), (7, "TRIlat")):
        expected = {i(name)} | {i(nb) for nb in CROSSTALK_NEIGHBOURS[name]}
        assert set(np.flatnonzero(X[c])) == expected


def test_eight_electrode_participant_is_the_same_arm_with_two_more_scales() -> None:
    a6 = make_arm("myoarm", np.random.default_rng(7))
    a8 = make_arm("myoarm+bra+trilat", np.random.default_rng(7))
    assert isinstance(a6, MyoArm) and isinstance(a8, MyoArm)
    assert a8.params.strength == a6.params.strength
    assert a8.params.crosstalk_scale[:6] == a6.params.crosstalk_scale
    assert len(a8.params.crosstalk_scale) == 8
    again = make_arm("myoarm+bra+trilat", np.random.default_rng(7))
    assert isinstance(again, MyoArm) and again.params == a8.params  # deterministic
    other = make_arm("myoarm+bra+trilat", np.random.default_rng(8))
    assert isinstance(other, MyoArm) and other.params.crosstalk_scale != a8.params.crosstalk_scale


def test_validation_names_the_set() -> None:
    with pytest.raises(ValueError, match="electrodes must be one of"):
        MyoArmParams(electrodes="all")
    with pytest.raises(ValueError, match="needs 8 values .*'paper\\+bra\\+trilat'"):
        MyoArmParams(electrodes="paper+bra+trilat")  # the default six scales
    with pytest.raises(ValueError, match="electrodes must be one of"):
        MyoArmParams.sample(np.random.default_rng(0), electrodes="paper+deltoid")


def test_participant_records_eight_named_channels() -> None:
    p = Participant(3, arm="myoarm+bra+trilat")
    assert p.emg_names == (*MUSCLE_NAMES, "brachialis", "triceps_lateral")
    assert p.traits.electrode_gain_mv.shape == (8,)
    rec = p.simulate_session(0.3, session_seed=0)
    assert rec.emg.shape == (300, 8) and rec.emg_names == p.emg_names
    assert np.all(np.isfinite(rec.emg)) and np.all(np.std(rec.emg, axis=0) > 0)
    again = Participant(3, arm="myoarm+bra+trilat").simulate_session(0.3, session_seed=0)
    np.testing.assert_array_equal(rec.emg, again.emg)
    assert rec.meta["arm"] == "myoarm+bra+trilat"


def test_assembly_trial_recording_has_the_eight_channels() -> None:
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    env = CollabAssemblyEnv(participant_seed=3, participant_arm="myoarm+bra+trilat", record_signals=True)
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    rec = env.trial_recording()
    assert rec.emg_names == (*MUSCLE_NAMES, "brachialis", "triceps_lateral")
    assert rec.emg.shape[1] == 8 and rec.emg.shape[0] == rec.angles.shape[0]


def test_participant_refuses_an_arm_whose_first_channels_are_not_the_papers() -> None:
    from myocollab.sim.participant import register_arm
    from myocollab.sim.participant.light_arm import make_light_arm

    def swapped(rng: np.random.Generator):  # type: ignore[no-untyped-def]
        arm = make_light_arm(rng)
        arm.recorded_muscles = (MUSCLE_NAMES[1], MUSCLE_NAMES[0], *MUSCLE_NAMES[2:])
        return arm

    register_arm("swapped_channels_for_test", swapped)
    with pytest.raises(ValueError, match=r"records \('triceps', 'biceps'.*expected .* first"):
        Participant(0, arm="swapped_channels_for_test")

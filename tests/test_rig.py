"""The Rig (issue 13): validation, JSON round-trip, mismatch messages, and the artifacts without
a torch model that carry it (recordings, skill criteria, the environment, the observation layout)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.config import SafetyLimits
from myocollab.data.recording import Recording
from myocollab.interfaces import OBS_LAYOUT, ObsLayout
from myocollab.rig import Rig, RigMismatch, RigNotice, RigParticipant, Timing, stored_rig
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.skill.criteria import SkillCriteria, extract_skill, load_criteria, save_criteria


# ------------------------------------------------------------------ the rig itself
def test_default_rig_is_the_config_numbers() -> None:
    r = Rig()
    assert (r.timing.emg_fs_hz, r.timing.model_rate_hz, r.timing.control_cycle_s, r.timing.physics_step_s) == (
        1000.0, 100.0, 0.05, 0.002)
    assert r.limits == SafetyLimits() and r.limits.v_max_m_s == 0.02 and r.limits.f_stop_n == 50.0
    assert r.timing.emg_per_cycle == 50 and r.timing.physics_per_cycle == 25 and r.timing.decimation == 10


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"emg_fs_hz": 1050.0}, "whole multiple of model_rate_hz"),
        ({"angle_fs_hz": 300.0}, "whole multiple of angle_fs_hz"),
        ({"control_cycle_s": 0.0505}, "whole number of EMG samples"),
        ({"control_cycle_s": 0.003, "physics_step_s": 0.002}, "whole multiple of physics_step_s"),
        ({"emg_fs_hz": -1.0}, "emg_fs_hz must be a finite number > 0"),
        ({"physics_step_s": float("nan")}, "physics_step_s must be a finite number > 0"),
    ],
)
def test_timing_refuses_rates_that_do_not_nest(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Timing(**kw)


def test_limits_and_participant_are_validated() -> None:
    with pytest.raises(ValueError, match="v_max_m_s must be > 0"):
        Rig.build(v_max_m_s=0.0)
    with pytest.raises(ValueError, match="f_stop_n must be > 0"):
        Rig.build(f_stop_n=-5.0)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        RigParticipant(seed=-1)
    with pytest.raises(ValueError, match="arm must be a non-empty string"):
        RigParticipant(arm="")
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['cycle'\]"):
        Rig.build(cycle=0.05)
    with pytest.raises(TypeError, match="Rig.timing must be a Timing"):
        Rig(timing="fast")  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None)
@given(
    fs=st.sampled_from([500.0, 1000.0, 2000.0]),
    cycle_ms=st.sampled_from([2, 10, 20, 50, 100]),
    v=st.floats(1e-4, 0.02),
    seed=st.integers(0, 10**6),
    arm=st.sampled_from(["light", "myoarm"]),
)
def test_json_round_trip(fs: float, cycle_ms: int, v: float, seed: int, arm: str) -> None:
    rig = Rig.build(emg_fs_hz=fs, angle_fs_hz=fs, control_cycle_s=cycle_ms / 1000, v_max_m_s=v,
                    participant_seed=seed, arm=arm, session=3)
    assert Rig.from_json(rig.to_json()) == rig
    assert Rig.from_dict(json.loads(json.dumps(rig.to_dict()))) == rig


def test_from_dict_names_bad_fields() -> None:
    d = Rig().to_dict()
    with pytest.raises(ValueError, match="format"):
        Rig.from_dict({**d, "format": "other"})
    with pytest.raises(ValueError, match=r"rig.timing: unknown field\(s\) \['fs'\]"):
        Rig.from_dict({**d, "timing": {"fs": 1.0}})
    with pytest.raises(ValueError, match=r"rig.limits: .*v_max_m_s must be > 0"):
        Rig.from_dict({**d, "limits": {**d["limits"], "v_max_m_s": 0}})
    with pytest.raises(ValueError, match="newer"):
        Rig.from_dict({**d, "version": 99})


def test_check_names_every_differing_field_with_both_values() -> None:
    run = Rig()
    other = Rig.build(emg_fs_hz=2000.0, angle_fs_hz=2000.0, v_max_m_s=0.01)
    with pytest.raises(RigMismatch) as e:
        run.check(other, what="artifact X")
    msg = str(e.value)
    assert "timing.emg_fs_hz: artifact X 2000 vs this rig 1000" in msg
    assert "limits.v_max_m_s: artifact X 0.01 vs this rig 0.02" in msg
    run.check(other, what="artifact X", parts=("timing.control_cycle_s", "participant"))  # those agree
    with pytest.raises(ValueError, match="unknown rig field"):
        run.check(other, what="x", parts=("timing.nope",))


def test_stored_rig_of_an_old_artifact_is_the_default_with_a_notice() -> None:
    with pytest.warns(RigNotice, match="thing T stores no rig"):
        assert stored_rig(None, what="thing T") == Rig()
    with pytest.raises(ValueError, match="thing T: invalid stored rig"):
        stored_rig({"format": "myocollab-rig", "timing": {"emg_fs_hz": 0}}, what="thing T")


# ------------------------------------------------------------------ recordings
def _rec(fs: float, seconds: float = 2.0, rig: Rig | None = None) -> Recording:
    n = int(fs * seconds)
    rng = np.random.default_rng(0)
    r = Recording(t=np.arange(n) / fs, emg=rng.standard_normal((n, 2)), fs_hz=fs, force=np.ones((n, 3)),
                  meta={"source": "test.h5"})
    return r if rig is None else r.with_rig(rig)


def test_recording_stores_its_rig_and_refuses_another_rate() -> None:
    rig500 = Rig.build(emg_fs_hz=500.0, angle_fs_hz=500.0)
    rec = _rec(500.0, rig=rig500)
    assert rec.rig == rig500
    with pytest.raises(RigMismatch, match="timing.emg_fs_hz: recording test.h5 500 vs this rig 1000"):
        rec.check_rig(Rig())  # up-sampling is not a safe conversion
    assert rec.check_rig(rig500) is rec
    with pytest.raises(RigMismatch, match="recording 1000 vs rig 500"):
        _rec(1000.0).with_rig(rig500)


def test_recording_is_down_sampled_to_the_rig_with_a_notice() -> None:
    rec = _rec(2000.0, rig=Rig.build(emg_fs_hz=2000.0, angle_fs_hz=2000.0))
    with pytest.warns(RigNotice, match="resampled from 2000 Hz to the rig's 1000 Hz"):
        out = rec.check_rig(Rig())
    assert out.fs_hz == 1000.0 and out.n_samples == 2000 and out.rig.timing.emg_fs_hz == 1000.0
    assert np.allclose(out.force[100:-100], 1.0, atol=1e-6)  # a constant stays constant
    assert any("resampled" in w for w in out.meta["warnings"])


def test_recording_participant_check_and_old_recordings() -> None:
    rec = _rec(1000.0, rig=Rig.build(participant_seed=3))
    rec.check_rig(Rig.build(participant_seed=4))  # participant not asked for: fine
    with pytest.raises(RigMismatch, match="participant.seed: recording test.h5 3 vs this rig 4"):
        rec.check_rig(Rig.build(participant_seed=4), participant=True)
    with pytest.warns(RigNotice, match="stores no rig"):
        assert _rec(1000.0).check_rig(Rig()).fs_hz == 1000.0


def test_simulated_session_carries_its_rig() -> None:
    from myocollab.sim.participant import Participant

    rig = Rig.build(participant_seed=2, arm="light")
    rec = Participant(2).simulate_session(0.2, 5, rig=rig)
    assert rec.rig == rig.with_participant(session=5)
    assert Participant(2).simulate_session(0.2, 5).rig.participant == RigParticipant(2, "light", 5)
    with pytest.raises(ValueError, match="participant seed: rig 2 vs this person 3"):
        Participant(3).simulate_session(0.2, 5, rig=rig)


# ------------------------------------------------------------------ skill criteria
def _criteria(rig: Rig | None) -> SkillCriteria:
    from myocollab.data.demos import Demonstration

    t = np.arange(200) * 0.01
    force = np.stack([np.sin(t), np.cos(t), 0.5 * np.sin(2 * t)], axis=1) * 5
    demo = Demonstration(t=t, force=force, velocity=0.002 * force)
    return extract_skill([demo], 0.05, rig=rig) if rig is not None else extract_skill([demo], 0.05)


def test_criteria_store_their_rig_and_refuse_another(tmp_path: Path) -> None:
    crit = _criteria(Rig())
    save_criteria(crit, tmp_path / "c.json", source="demos.h5")
    back = load_criteria(tmp_path / "c.json", rig=Rig())
    assert back.equals(crit) and back.rig == Rig() and crit.rig == Rig()
    with pytest.raises(RigMismatch, match="timing.control_cycle_s: skill criteria .*c.json 0.05 vs this rig 0.01"):
        load_criteria(tmp_path / "c.json", rig=Rig.build(control_cycle_s=0.01))
    with pytest.raises(RigMismatch, match="limits.v_max_m_s: skill criteria .* 0.02 vs this rig 0.01"):
        load_criteria(tmp_path / "c.json", rig=Rig.build(v_max_m_s=0.01))
    with pytest.raises(RigMismatch, match="dt_s 0.01 s vs the rig's control cycle 0.05 s"):
        extract_skill([], 0.01, rig=Rig())


def test_criteria_written_before_rigs_still_load(tmp_path: Path) -> None:
    d = _criteria(None).to_dict()
    d.pop("rig")
    (tmp_path / "old.json").write_text(json.dumps({**d, "source": "x"}))
    with pytest.warns(RigNotice, match="store no rig"):
        old = load_criteria(tmp_path / "old.json", rig=Rig())
    assert old.rig is None and old.dt_s == 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RigNotice)
        with pytest.raises(RigMismatch, match="timing.control_cycle_s: skill criteria .*old.json 0.05 vs this rig 0.02"):
            load_criteria(tmp_path / "old.json", rig=Rig.build(control_cycle_s=0.02))


# ------------------------------------------------------------------ the world
def test_assembly_config_from_and_against_the_rig() -> None:
    rig = Rig.build(control_cycle_s=0.02, v_max_m_s=0.01, f_stop_n=40.0)
    cfg = AssemblyConfig.from_rig(rig, friction=0.2)
    assert (cfg.control_cycle_s, cfg.v_max_m_s, cfg.f_stop_n, cfg.friction) == (0.02, 0.01, 40.0, 0.2)
    cfg.check_rig(rig)
    with pytest.raises(RigMismatch, match="timing.control_cycle_s: AssemblyConfig 0.05 vs this rig 0.02"):
        AssemblyConfig().check_rig(rig)
    with pytest.raises(ValueError, match="come from the rig"):
        AssemblyConfig.from_rig(rig, v_max_m_s=0.02)


def test_env_runs_on_the_rig_and_refuses_disagreeing_arguments() -> None:
    from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward

    rig = Rig.build(participant_seed=4, control_cycle_s=0.02, watchdog_cycles=3)
    env = CollabAssemblyEnv(rig=rig, reward=NullReward())
    assert env.rig == rig and env.config.control_cycle_s == 0.02 and env.participant_seed == 4
    assert env.safety_rule.limits == rig.limits
    obs, _ = env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3))
    assert info["t_s"] == pytest.approx(0.02) and env.trial_record().meta["rig"] == rig.to_dict()
    with pytest.raises(ValueError, match="participant_seed: argument 5 vs rig 4"):
        CollabAssemblyEnv(rig=rig, participant_seed=5, reward=NullReward())
    with pytest.raises(RigMismatch, match="timing.control_cycle_s: AssemblyConfig 0.05 vs this rig 0.02"):
        CollabAssemblyEnv(rig=rig, config=AssemblyConfig(), reward=NullReward())
    # without a rig the env describes its own
    plain = CollabAssemblyEnv(participant_seed=2, participant_arm="light", reward=NullReward())
    assert plain.rig.participant == RigParticipant(2, "light", 1) and plain.rig.timing.control_cycle_s == 0.05


def test_env_refuses_criteria_of_another_cycle() -> None:
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    crit = _criteria(None)  # 50 ms
    env = CollabAssemblyEnv(criteria=crit)
    assert env.criteria is crit  # the reward's criteria, for the report
    with pytest.raises(ValueError, match="computed at a 0.05 s cycle, the environment runs a 0.02 s cycle"):
        CollabAssemblyEnv(criteria=crit, rig=Rig.build(control_cycle_s=0.02))


# ------------------------------------------------------------------ named observations
def test_observation_layout_names_the_env_observation() -> None:
    from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward

    for extra in (False, True):
        env = CollabAssemblyEnv(extra_obs=extra, reward=NullReward())
        assert env.obs_layout == ObsLayout(extra=extra)
        assert env.observation_space.shape == (env.obs_layout.size,)
        obs, info = env.reset(seed=1)
        obs, _, _, _, info = env.step(np.array([0.01, 0.0, 0.0]))
        f, df = env.obs_layout.split(obs)
        assert np.allclose(f, env.trial_record().force_obs_n[-1])
        if extra:
            assert np.allclose(env.obs_layout.field(obs, "position"), info["position_m"])
            assert np.allclose(env.obs_layout.field(obs, "velocity"), env.physics.velocity_m_s())
        else:
            with pytest.raises(KeyError, match="fields are"):
                env.obs_layout.field(obs, "position")


def test_observation_layout_hand_case() -> None:
    lay = ObsLayout(extra=True)
    obs = lay.pack(np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0]), np.array([7.0, 8.0, 9.0]),
                   np.array([10.0, 11.0, 300.0]))
    assert obs.tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 200]  # clipped to the limit
    assert OBS_LAYOUT.force(obs).tolist() == [1, 2, 3] and OBS_LAYOUT.dforce(obs).tolist() == [4, 5, 6]
    assert lay.slices()["velocity"] == slice(9, 12) and OBS_LAYOUT.names == ("force", "dforce")
    with pytest.raises(ValueError, match="needs position and velocity"):
        lay.pack(np.zeros(3), np.zeros(3))

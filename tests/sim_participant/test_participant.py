"""Participant: sessions, the closed-loop stream, determinism, and the EMG-force relation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from myocollab.config import ANGLE_NAMES, FORCE_NAMES, MUSCLE_NAMES
from myocollab.sim.participant import Participant, ParticipantConfig, StreamChunk
from myocollab.sim.participant.light_arm import LIGHT_MUSCLE_NAMES


@pytest.fixture(scope="module")
def rec():
    return Participant(3).simulate_session(12.0, session_seed=1)


def test_recording_shapes_units_and_meta(rec) -> None:
    assert rec.n_samples == 12000 and rec.fs_hz == 1000.0
    assert rec.emg.shape == (12000, 6) and rec.angles.shape == (12000, 4) and rec.force.shape == (12000, 3)
    assert rec.emg_names == MUSCLE_NAMES and rec.angle_names == ANGLE_NAMES and rec.force_names == FORCE_NAMES
    assert rec.units == {"emg": "mV", "angles": "deg", "force": "N", "t": "s"}
    np.testing.assert_allclose(np.diff(rec.t), 1e-3)
    assert rec.meta["source"] == "simulated" and rec.meta["arm"] == "light"
    assert rec.meta["seeds"] == {"participant": 3, "session": 1}
    assert rec.meta["participant"] == "sim3" and rec.meta["session"] == "s1"
    assert rec.meta["body"]["height_m"] == pytest.approx(Participant(3).arm.params.height_m, abs=1e-3)
    assert 0.0 < rec.meta["neuromuscular"]["cocontraction"] <= 0.5
    assert all(np.all(np.isfinite(a)) for a in (rec.emg, rec.angles, rec.force))


def test_recording_values_are_physiological(rec) -> None:
    rms = np.sqrt(np.mean(rec.emg**2, axis=0))
    assert np.all(rms > 0.005) and np.all(rms < 2.0)  # surface EMG, mV
    assert abs(np.mean(rec.emg)) < 0.01  # no DC
    fmag = np.linalg.norm(rec.force, axis=1)
    assert fmag.max() < 60 and np.percentile(fmag, 90) > 8  # free guiding up to ~40 N
    assert np.all(rec.angles[:, 0] > 20) and np.all(rec.angles[:, 0] < 150)  # elbow, deg
    assert np.ptp(rec.angles, axis=0).min() > 1.0  # the posture changes during guiding


def test_same_seeds_repeat_and_other_seeds_differ(rec) -> None:
    again = Participant(3).simulate_session(2.0, session_seed=1)
    per_length = {k: again.meta[k] for k in ("warnings", "hand_position_m", "protocol_time_s")}
    assert again.slice(0, 2000).equals(rec.slice(0, 2000).with_meta(**per_length))
    other_session = Participant(3).simulate_session(2.0, session_seed=2)
    other_person = Participant(4).simulate_session(2.0, session_seed=1)
    assert not np.allclose(other_session.emg, rec.emg[:2000])
    assert not np.allclose(other_person.emg, rec.emg[:2000])
    # A new session of the same person keeps their body; another person has another body.
    assert Participant(3).arm.params.height_m == Participant(3).arm.params.height_m
    assert Participant(3).arm.params.height_m != Participant(4).arm.params.height_m


def test_hand_stays_in_the_workspace_during_a_session() -> None:
    p = Participant(5)
    stream = p.stream(0)
    from myocollab.sim.participant.protocol import AdmittanceRobot, FreeGuidingProtocol

    protocol = FreeGuidingProtocol(p.config, np.random.default_rng(0))
    robot = AdmittanceRobot(p.config)
    pos = p.workspace_center_m
    lo = p.workspace_center_m - p.workspace_half_extent_m
    hi = p.workspace_center_m + p.workspace_half_extent_m
    for k in range(800):  # 8 s at 100 Hz
        out = stream.step(pos, protocol.demand(k * 0.01, pos), 10)
        assert out.in_reach
        pos = robot.move(out.hand_pos_m, out.force_measured_n.mean(axis=0), 0.01)
        assert np.all(pos >= lo - 1e-12) and np.all(pos <= hi + 1e-12)


def _step_force_run(p: Participant, seconds: float = 16.0, seed: int = 0):
    stream = p.stream(0)
    rng = np.random.default_rng(seed)
    pos = p.workspace_center_m
    chunks: list[StreamChunk] = []
    force = np.zeros(3)
    for i in range(int(seconds / 0.05)):
        if i % 16 == 0:
            force = rng.normal(0, 12, 3)
        chunks.append(stream.step(pos, force, 50))
    return chunks


def test_stream_chunk_shapes_and_produced_force_follows_demand() -> None:
    p = Participant(6)
    stream = p.stream(0)
    pos = p.workspace_center_m
    demand = np.array([8.0, -5.0, 10.0])
    for _ in range(20):  # 1 s of constant demand
        out = stream.step(pos, demand, 50)
    assert out.emg.shape == (50, 6) and out.angles_deg.shape == (50, 4)
    assert out.force_measured_n.shape == (50, 3) and out.force_produced_n.shape == (3,)
    assert out.activation.shape == (50, len(LIGHT_MUSCLE_NAMES))
    # Steady state: produced force equals the demand up to the motor noise.
    assert np.linalg.norm(out.force_produced_n - demand) < 0.1 * np.linalg.norm(demand) + 0.5
    np.testing.assert_allclose(out.force_measured_n.mean(axis=0), out.force_true_n.mean(axis=0), atol=1.0)
    np.testing.assert_allclose(out.angles_deg[-1], np.degrees(out.q_rad), atol=5.0)


def test_emg_correlates_positively_with_muscle_force() -> None:
    p = Participant(2)
    chunks = _step_force_run(p)
    act = np.concatenate([c.activation for c in chunks])
    emg = np.concatenate([c.emg for c in chunks])
    b, a = signal.butter(2, 5.0, fs=1000.0)
    env = signal.filtfilt(b, a, np.abs(emg), axis=0)
    fmag = np.linalg.norm(np.concatenate([c.force_true_n for c in chunks]), axis=1)
    for ch in range(6):
        assert np.corrcoef(env[:, ch], act[:, ch])[0, 1] > 0.5, MUSCLE_NAMES[ch]
        assert np.corrcoef(env[:, ch], fmag)[0, 1] > 0.0, MUSCLE_NAMES[ch]


def test_emg_leads_force_by_tens_of_milliseconds(rec) -> None:
    b, a = signal.butter(2, 5.0, fs=1000.0)
    env = signal.filtfilt(b, a, np.abs(rec.emg - rec.emg.mean(axis=0)), axis=0)  # zero phase
    x = np.column_stack([env, np.ones(len(env))])
    scores = {}
    for lag in range(-60, 161, 5):  # force at t + lag explained by EMG at t
        xs, ys = (x[: len(x) - lag], rec.force[lag:]) if lag >= 0 else (x[-lag:], rec.force[:lag])
        w, *_ = np.linalg.lstsq(xs, ys, rcond=None)
        scores[lag] = 1 - np.sum((ys - xs @ w) ** 2) / np.sum((ys - ys.mean(axis=0)) ** 2)
    best = max(scores, key=scores.get)
    assert 15 <= best <= 100, scores
    assert scores[best] > 0.7


def test_stream_is_deterministic_and_reset_starts_a_new_trial() -> None:
    p = Participant(7)
    s1, s2 = p.stream(3), p.stream(3)
    pos = p.workspace_center_m + [0.02, -0.01, 0.03]
    a = [s1.step(pos, np.array([5.0, 0, 2]), 50) for _ in range(3)]
    b = [s2.step(pos, np.array([5.0, 0, 2]), 50) for _ in range(3)]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.emg, y.emg)
        np.testing.assert_array_equal(x.force_measured_n, y.force_measured_n)
    s1.reset()
    c = s1.step(pos, np.array([5.0, 0, 2]), 50)
    assert not np.array_equal(c.emg, a[0].emg)  # trial 1 has its own noise
    s3 = p.stream(3)
    s3.reset()
    np.testing.assert_array_equal(s3.step(pos, np.array([5.0, 0, 2]), 50).emg, c.emg)


def test_stream_flags_out_of_reach_and_rejects_bad_input() -> None:
    p = Participant(1)
    stream = p.stream(0)
    out = stream.step(p.workspace_center_m + [-1.0, 0.0, 0.0], np.zeros(3), 10)
    assert not out.in_reach and np.all(np.isfinite(out.emg))
    with pytest.raises(ValueError, match="hand_force_n"):
        stream.step(p.workspace_center_m, np.array([np.inf, 0, 0]), 10)
    with pytest.raises(ValueError, match="hand_pos_m"):
        stream.step(np.zeros(2), np.zeros(3), 10)
    with pytest.raises(ValueError, match="n_samples"):
        stream.step(p.workspace_center_m, np.zeros(3), 0)
    with pytest.raises(ValueError, match="fs_hz"):
        p.stream(0, fs_hz=100.0)


def test_participant_validation() -> None:
    with pytest.raises(ValueError, match="seed"):
        Participant(-1)
    with pytest.raises(ValueError, match="unknown arm backend"):
        Participant(0, arm="nonsense")
    with pytest.raises(ValueError, match="seconds"):
        Participant(0).simulate_session(0.0, 0)
    with pytest.raises(ValueError, match="session_seed"):
        Participant(0).simulate_session(1.0, -3)
    with pytest.raises(ValueError, match="share_rate_hz"):
        Participant(0).simulate_session(1.0, 0, fs_hz=1024.0)


def test_other_sample_rates_and_progress_callback() -> None:
    calls: list[tuple[int, int]] = []
    rec = Participant(0).simulate_session(1.0, 0, fs_hz=2000.0, progress=lambda k, n: calls.append((k, n)))
    assert rec.n_samples == 2000 and rec.fs_hz == 2000.0
    assert calls[-1] == (2000, 2000) and len(calls) >= 10


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="force_min_n"):
        ParticipantConfig(force_min_n=50.0)
    with pytest.raises(ValueError, match="hold_s"):
        ParticipantConfig(hold_s=(2.0, 1.0))
    with pytest.raises(ValueError, match="workspace_half_extent_m"):
        ParticipantConfig(workspace_half_extent_m=(0.1, 0.0, 0.1))
    with pytest.raises(ValueError, match="admittance_damping"):
        ParticipantConfig(admittance_damping_n_s_m=0.0)


@settings(max_examples=6, deadline=None)
@given(st.floats(min_value=0.05, max_value=0.4), st.floats(min_value=0.05, max_value=0.4))
def test_session_prefix_does_not_depend_on_its_length(a: float, b: float) -> None:
    # Lengths on the 10 ms sub-step grid: the session is causal, so the shorter one is a prefix.
    short, long_ = sorted((round(a, 2), round(a + b, 2)))
    p = Participant(9)
    rec_short = p.simulate_session(short, session_seed=4)
    rec_long = p.simulate_session(long_, session_seed=4)
    n = rec_short.n_samples
    np.testing.assert_array_equal(rec_long.emg[:n], rec_short.emg)
    np.testing.assert_array_equal(rec_long.angles[:n], rec_short.angles)
    np.testing.assert_array_equal(rec_long.force[:n], rec_short.force)

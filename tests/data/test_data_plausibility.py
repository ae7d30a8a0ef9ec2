"""Plausibility warnings (the common unit mistakes): each triggered once and not triggered once;
and ``force train``'s refusal of a channel that is flat for the whole recording."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording
from myocollab.data.recording import Recording
from myocollab.data.validate import flat_channels, plausibility_warnings, validate_recording


def _warn(rec: Recording) -> list[str]:
    return plausibility_warnings(rec, source="rec")


def _only(rec: Recording, needle: str) -> str:
    hits = [w for w in _warn(rec) if needle in w]
    assert len(hits) == 1, _warn(rec)
    return hits[0]


def test_good_recording_has_no_plausibility_warning(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert _warn(rec) == []
    assert validate_recording(rec, source="rec") == []


# --------------------------------------------------------------------------- angles in radians
def test_angles_in_radians_warned_with_column_and_range(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert rec.angles is not None
    rad = replace(rec, angles=np.deg2rad(rec.angles))
    w = _only(rad, "radians?")
    for name in rec.angle_names:
        assert f"'{name}'" in w
    lo, hi = np.deg2rad(rec.angles[:, 0]).min(), np.deg2rad(rec.angles[:, 0]).max()
    assert f"{lo:.4g}..{hi:.4g}" in w


def test_angles_in_degrees_or_declared_radians_not_warned(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert rec.angles is not None
    assert not any("radians" in w for w in _warn(rec))
    # a recording that says its angles are radians is taken at its word
    rad = replace(rec, angles=np.deg2rad(rec.angles), units={**rec.units, "angles": "rad"})
    assert not any("radians" in w for w in _warn(rad))
    # one joint of the arm moving a lot is enough to read the set as degrees
    small = rec.angles.copy()
    small[:, 1:] = 3.0 + 0.1 * small[:, 1:] / 40.0
    assert not any("radians" in w for w in _warn(replace(rec, angles=small)))


# --------------------------------------------------------------------------- time in ms / slow EMG
def test_time_in_ms_warned_with_the_rate_it_would_give(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    ms = replace(rec, t=rec.t * 1000.0, fs_hz=1.0)
    w = _only(ms, "below 200 Hz")
    assert "EMG rate 1 Hz" in w and "milliseconds the rate is 1000 Hz" in w and "'t'" in w


def test_slow_emg_rate_warned_without_ms_hint_when_ms_cannot_explain_it(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory(fs_hz=100.0, n=500)
    w = _only(rec, "below 200 Hz")
    assert "EMG rate 100 Hz" in w and "milliseconds the rate is 100000 Hz" in w
    slow = recording_factory(fs_hz=0.1, n=50)
    assert "milliseconds" not in _only(slow, "below 200 Hz")


def test_myo_rate_200_hz_not_warned(recording_factory: Callable[..., Recording]) -> None:
    assert not any("below" in w for w in _warn(recording_factory(fs_hz=200.0, n=400)))


# --------------------------------------------------------------------------- rectified EMG
def test_rectified_emg_warned_per_channel(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    rect = replace(rec, emg=np.abs(rec.emg))
    w = _only(rect, "every sample >= 0")
    for name in rec.emg_names:
        assert f"'{name}' min" in w
    one = rec.emg.copy()
    one[:, 2] = np.abs(one[:, 2])
    w = _only(replace(rec, emg=one), "every sample >= 0")
    assert f"'{rec.emg_names[2]}' min" in w and f"'{rec.emg_names[0]}'" not in w


def test_raw_emg_and_flat_channel_not_called_rectified(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert not any("rectified" in w for w in _warn(rec))
    flat = rec.emg.copy()
    flat[:, 0] = 0.0  # flat: reported by the quality check, not as rectified
    assert not any("rectified" in w for w in _warn(replace(rec, emg=flat)))


# --------------------------------------------------------------------------- EMG amplitude vs mV
def test_emg_in_volts_warned(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    w = _only(replace(rec, emg=rec.emg / 1000.0), "volts?")
    assert "declared in mV" in w and "RMS of" in w


def test_emg_in_microvolts_warned(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    w = _only(replace(rec, emg=rec.emg * 1000.0), "uV or ADC counts?")
    assert "'emg1' RMS" in w


def test_emg_amplitude_not_checked_for_other_units_or_plausible_mv(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert not any("declared in mV" in w for w in _warn(rec))
    counts = replace(rec, emg=np.round(rec.emg * 500.0), units={**rec.units, "emg": "a.u."})  # Myo-like
    assert not any("declared in mV" in w for w in _warn(counts))


# --------------------------------------------------------------------------- CLI
def test_data_check_prints_plausibility_warning(tmp_path: Path, recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    assert rec.angles is not None
    path = write_recording(replace(rec, angles=np.deg2rad(rec.angles)), tmp_path / "rad.csv")
    res = CliRunner().invoke(app, ["data", "check", str(path)])
    assert res.exit_code == 0, res.output
    assert "radians?" in res.output and "'elbow'" in res.output and "no warnings" not in res.output


def test_flat_channels_detects_only_whole_recording_flat(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory()
    emg = rec.emg.copy()
    emg[:, 1] = 0.25
    emg[:1000, 3] = 0.0  # flat for half of it only
    assert flat_channels(emg) == [1]


def _flat_recording(tmp_path: Path, rec: Recording) -> Path:
    emg = rec.emg.copy()
    emg[:, 2] = 0.0
    return write_recording(replace(rec, emg=emg), tmp_path / "flat.npz")


FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]


def test_force_train_refuses_a_flat_channel_and_drops_it_on_request(tmp_path: Path, recording_factory: Callable[..., Recording]) -> None:
    path = _flat_recording(tmp_path, recording_factory(n=6000, seed=3))
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(path), "--model", "fos", "--out", str(tmp_path / "m"), *FEAT])
    assert res.exit_code == 2
    assert "'emg3' flat for the whole recording" in res.output and "--drop-channel emg3" in res.output
    assert "warning(s)" in res.output  # the recording's warnings are shown first
    assert not (tmp_path / "m").exists()
    res = runner.invoke(app, ["force", "train", "--data", str(path), "--model", "fos", "--out", str(tmp_path / "m"),
                              "--drop-channel", "emg3", *FEAT])
    assert res.exit_code == 0, res.output
    cfg = json.loads((tmp_path / "m" / "config.json").read_text())
    assert cfg["spec"]["emg_names"] == ["emg1", "emg2", "emg4", "emg5", "emg6"]
    res = runner.invoke(app, ["force", "train", "--data", str(path), "--model", "fos", "--out", str(tmp_path / "m2"),
                              "--drop-channel", "emg9", *FEAT])
    assert res.exit_code == 2 and "no EMG channel(s) ['emg9']" in res.output
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(path),
                              "--drop-channel", "emg3"])
    assert res.exit_code == 0, res.output


def test_force_train_shows_the_recordings_warnings(tmp_path: Path, recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory(n=6000, seed=4)
    path = write_recording(replace(rec, emg=rec.emg / 1000.0), tmp_path / "volts.npz")
    res = CliRunner().invoke(app, ["force", "train", "--data", str(path), "--model", "fos", "--out",
                                   str(tmp_path / "m"), *FEAT])
    assert res.exit_code == 0, res.output
    assert "volts?" in res.output


def test_drop_emg_refuses_to_drop_everything(recording_factory: Callable[..., Recording]) -> None:
    rec = recording_factory(n_emg=2)
    with pytest.raises(ValueError, match="would leave no EMG channel"):
        rec.drop_emg(list(rec.emg_names))
    assert rec.drop_emg(["emg1"]).meta["dropped_emg"] == ["emg1"]


@pytest.mark.realdata
def test_real_recordings_raise_no_plausibility_warning(shared_data: Path) -> None:
    """Real files of the three datasets: none of the unit-mistake warnings is raised (none applies)."""
    from myocollab.data.realdata import load_atusa_csv, load_dutra_mat, load_jiruifu

    recs = [
        load_jiruifu(shared_data / "jiruifu-noraxon-elbow-angle"),
        load_dutra_mat(shared_data / "dutra-myo-grasp-fsr" / "EMG_Data_and_Force_signals" / "EMG_force_datalog"
                       / "recording_force_v7.mat"),
        load_atusa_csv(shared_data / "atusa-myo-grip-ati" / "Dataset" / "Raw" / "01.csv"),
    ]
    for rec in recs:
        assert plausibility_warnings(rec, source="real") == [], rec.meta.get("dataset")

"""Loaders of the shared real recordings (skip when ../shared/data is absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from myocollab.data.io import detect_format, read_recording, write_recording
from myocollab.data.realdata import (
    dutra_force_n,
    load_atusa_csv,
    load_dutra_mat,
    load_jiruifu,
    parse_atusa_fz,
)

DUTRA = "dutra-myo-grasp-fsr/EMG_Data_and_Force_signals/EMG_force_datalog"
ATUSA = "atusa-myo-grip-ati/Dataset/Raw"
JIRUIFU = "jiruifu-noraxon-elbow-angle"


def test_dutra_calibration_hand_case() -> None:
    # 1023 counts = 5 V: 0.972*125 + 2.016*25 + 12.813*5 = 121.5 + 50.4 + 64.065
    assert dutra_force_n(np.array([0.0, 1023.0])) == pytest.approx([0.0, 235.965])


def test_atusa_fz_recipe_on_synthetic_cells() -> None:
    fz, clean = parse_atusa_fz(["4", "01022", "0950", "018620", "155901439", "00", "07"])
    assert clean.tolist() == [False, True, True, False, False, True, True]
    # 4 -> held at 1022 (before the first clean row); the glued rows interpolate 950 -> 0
    assert fz.tolist() == pytest.approx([1022, 1022, 950, 950 * 2 / 3, 950 / 3, 0, 7])
    with pytest.raises(ValueError, match="no clean"):
        parse_atusa_fz(["x", "123456"])


@pytest.mark.realdata
def test_dutra_raw_file_in_newtons(shared_data: Path) -> None:
    rec = load_dutra_mat(shared_data / DUTRA / "recording_force_v7.mat")
    assert rec.fs_hz == 200.0 and rec.emg.shape[1] == 8 and rec.force_names == ("grip",)
    assert rec.units["force"] == "N" and rec.units["emg"] == "a.u."
    assert rec.emg.min() >= -128 and rec.emg.max() <= 127
    assert 40.0 < rec.force.max() < 50.0  # type: ignore[union-attr]  # SOURCE.md: 0-45.5 N over raw files
    assert rec.meta["myo_entradas"] == [1, 7, 8]


@pytest.mark.realdata
def test_dutra_normalised_file_is_au_with_a_warning(shared_data: Path) -> None:
    rec = load_dutra_mat(shared_data / DUTRA / "recording_force_v1.mat")
    assert rec.units["force"] == "a.u." and rec.force.max() == 1.0  # type: ignore[union-attr]
    assert rec.emg.min() == -128 and np.array_equal(rec.emg, np.round(rec.emg))  # scaled back from raw/128
    assert any("normalised-only" in w for w in rec.meta["warnings"])


@pytest.mark.realdata
def test_dutra_known_duplicates_are_flagged(shared_data: Path) -> None:
    a = load_dutra_mat(shared_data / DUTRA / "recording_force_v10.mat")
    b = load_dutra_mat(shared_data / DUTRA / "recording_force_v10_2.mat")
    assert a.meta["emg_sha1"] == b.meta["emg_sha1"] and b.meta["duplicate_of"] == "recording_force_v10"
    assert any("dedupe" in w for w in b.meta["warnings"])


@pytest.mark.realdata
def test_atusa_file(shared_data: Path) -> None:
    p = shared_data / ATUSA / "01.csv"
    assert detect_format(p) == "atusa"
    rec = load_atusa_csv(p)
    n = rec.n_samples
    assert 12_000 < n < 12_300 and rec.fs_hz == pytest.approx(n / 50.0)
    assert rec.units["force"] == "counts" and rec.force_names == ("fz",)
    assert 0.70 <= rec.meta["fz_clean_fraction"] <= 0.84  # SOURCE.md sanity figure
    assert 0.6 < rec.meta["emg_repeat_fraction"] < 0.8
    assert np.percentile(rec.force, 5) == pytest.approx(0.0)  # baseline removed
    interp = load_atusa_csv(p, repeats="interpolate", baseline_percentile=None)
    assert interp.meta["emg_repeat_fraction"] == rec.meta["emg_repeat_fraction"]
    fresh = np.r_[True, np.any(np.diff(rec.emg, axis=0) != 0, axis=1)]
    assert np.array_equal(interp.emg[fresh], rec.emg[fresh])  # fresh rows untouched
    assert not np.array_equal(interp.emg, rec.emg)  # repeated rows filled in


@pytest.mark.realdata
def test_jiruifu_alignment(shared_data: Path, tmp_path: Path) -> None:
    rec = load_jiruifu(shared_data / JIRUIFU)
    assert rec.fs_hz == 2000.0 and rec.emg_names == ("biceps", "brachioradialis", "triceps_lateral")
    assert rec.angles is not None and rec.angles.shape == (rec.n_samples, 1) and rec.angle_names == ("elbow",)
    assert rec.n_samples == 53_471  # 53,480 EMG rows minus the 9 after the last angle sample
    assert 0.2 < rec.angles.min() < 0.4 and 159 < rec.angles.max() < 160  # SOURCE.md: 0.3-159.3 deg
    assert rec.force is None
    # every 10th EMG sample sits exactly on an angle sample: the interpolation returns it unchanged
    import csv

    with open(next((shared_data / JIRUIFU).rglob("*Flexion.csv")), encoding="utf-8-sig") as fh:
        ang = np.array([float(r["value"]) for r in csv.DictReader(fh)])
    assert np.allclose(rec.angles[::10, 0], ang[: rec.angles[::10].shape[0]], atol=1e-9)
    back = read_recording(write_recording(rec, tmp_path / "j.npz"))
    assert back.equals(rec)


def _fake_dutra(path: Path, *, normalised: bool = False, n: int = 400, bad: bool = False) -> Path:
    import scipy.io as sio

    rng = np.random.default_rng(7)
    emg = rng.integers(-60, 60, size=(n, 8)).astype(np.int16)
    counts = (200 + 100 * np.sin(np.arange(n) / 50.0)).astype(np.uint16)[:, None]
    if normalised:
        sio.savemat(path, {"emg": emg / 128.0, "Force": counts.T / counts.max(), "Myo_entradas": np.array([[1, 3, 8]])})
    else:
        sio.savemat(path, {"emg": emg, "Force": counts[: n - 1] if bad else counts, "Myo_entradas": np.array([[4, 5, 6]])})
    return path


def test_dutra_loader_on_synthetic_files(tmp_path: Path) -> None:
    raw = load_dutra_mat(_fake_dutra(tmp_path / "recording_force_v10_2.mat"))
    assert raw.units["force"] == "N" and raw.fs_hz == 200.0 and raw.meta["duplicate_of"] == "recording_force_v10"
    counts = (200 + 100 * np.sin(np.arange(400) / 50.0)).astype(np.uint16)
    assert np.allclose(raw.force[:, 0], dutra_force_n(counts))  # type: ignore[index]
    norm = load_dutra_mat(_fake_dutra(tmp_path / "recording_force_v1.mat", normalised=True))
    assert norm.units["force"] == "a.u." and np.array_equal(norm.emg, raw.emg)  # raw/128 scaled back exactly
    from myocollab.data.validate import RecordingError

    with pytest.raises(RecordingError, match="'Force' has 399 samples"):
        load_dutra_mat(_fake_dutra(tmp_path / "x.mat", bad=True))


def test_convert_folder_writes_the_valid_files_and_exits_2(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    src = tmp_path / "src"
    src.mkdir()
    _fake_dutra(src / "a.mat")
    _fake_dutra(src / "b.mat", bad=True)
    res = CliRunner().invoke(app, ["data", "convert", str(src), str(tmp_path / "out"), "--format", "dutra"])
    assert res.exit_code == 2 and "1 of 2 file(s) invalid" in " ".join(res.output.split())
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.npz"]

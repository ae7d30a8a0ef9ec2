"""`myocollab data features` and `myocollab data plot` (Figure 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.config import FeatureConfig
from myocollab.data.io import read_recording, write_recording
from myocollab.data.recording import Recording
from myocollab.signals.features import extract_decimated

runner = CliRunner()


def _rec(n: int = 3000, fs: float = 1000.0, c: int = 3) -> Recording:
    rng = np.random.default_rng(0)
    t = np.arange(n) / fs
    env = 0.2 + 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None]
    emg = env * rng.standard_normal((n, c)) + 0.05 * np.sin(2 * np.pi * 50 * t)[:, None]
    force = np.stack([np.sin(t), np.cos(t), t], axis=1)
    return Recording(t=t, emg=emg, fs_hz=fs, force=force, meta={"source": "synthetic"})


def test_features_writes_decimated_features(tmp_path: Path) -> None:
    src = write_recording(_rec(), tmp_path / "raw.npz")
    out = tmp_path / "feat.npz"
    res = runner.invoke(app, ["data", "features", str(src), "--out", str(out), "--rms-window", "32"])
    assert res.exit_code == 0, res.output
    got = read_recording(out)
    rec = _rec()
    cfg = FeatureConfig(rms_window=32)
    np.testing.assert_allclose(got.emg, extract_decimated(rec.emg, 1000.0, cfg), rtol=1e-12)
    assert got.fs_hz == 100.0 and got.units["emg"] == "mV RMS"
    np.testing.assert_allclose(got.t, rec.t[9::10])
    np.testing.assert_allclose(got.force, rec.force[9::10])
    assert got.meta["features"]["rms_window"] == 32 and got.meta["features"]["decimation"] == 10


def test_features_options_and_errors(tmp_path: Path) -> None:
    src = write_recording(_rec(), tmp_path / "raw.npz")
    out = tmp_path / "f.npz"
    res = runner.invoke(app, ["data", "features", str(src), "--out", str(out), "--no-denoise", "--zeta", "1",
                              "--model-rate", "1000"])
    assert res.exit_code == 0, res.output
    cfg = FeatureConfig(lpf_zeta=1.0, denoise=False, model_rate_hz=1000.0)
    np.testing.assert_allclose(read_recording(out).emg, extract_decimated(_rec().emg, 1000.0, cfg), rtol=1e-12)
    bad = tmp_path / "bad.npz"
    res = runner.invoke(app, ["data", "features", str(src), "--out", str(bad), "--model-rate", "300"])
    assert res.exit_code == 2 and "whole multiple" in res.output and not bad.exists()
    res = runner.invoke(app, ["data", "features", str(src), "--out", str(bad), "--zeta", "2"])
    assert res.exit_code == 2 and "lpf_zeta" in res.output and not bad.exists()
    res = runner.invoke(app, ["data", "features", str(tmp_path / "missing.npz"), "--out", str(bad)])
    assert res.exit_code == 2 and not bad.exists()


def test_features_low_rate_reports_denoiser_notes(tmp_path: Path) -> None:
    src = write_recording(_rec(n=1000, fs=200.0, c=2), tmp_path / "myo.npz")
    out = tmp_path / "f.npz"
    res = runner.invoke(app, ["data", "features", str(src), "--out", str(out)])
    assert res.exit_code == 0, res.output
    got = read_recording(out)
    assert got.meta["features"]["denoiser_notes"] and any("denoiser" in w for w in got.meta["warnings"])


def test_plot_writes_figure(tmp_path: Path) -> None:
    src = write_recording(_rec(), tmp_path / "raw.npz")
    fig = tmp_path / "fig" / "fig3.png"
    res = runner.invoke(app, ["data", "plot", str(src), "--out", str(fig), "-c", "1", "-c", "3", "--seconds", "2"])
    assert res.exit_code == 0, res.output
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = runner.invoke(app, ["data", "plot", str(src), "--out", str(tmp_path / "x.png"), "-c", "9"])
    assert res.exit_code == 2 and "channels 1..3" in res.output and not (tmp_path / "x.png").exists()
    res = runner.invoke(app, ["data", "plot", str(src), "--out", str(tmp_path / "y.png"), "--start", "99"])
    assert res.exit_code == 2 and "outside the recording" in res.output


@pytest.mark.realdata
def test_features_on_real_myo_recording(shared_data: Path, tmp_path: Path) -> None:
    mat = shared_data / "dutra-myo-grasp-fsr" / "EMG_Data_and_Force_signals" / "EMG_force_datalog" / "recording_force_v1.mat"
    if not mat.exists():
        pytest.skip("dutra recording absent")
    out = tmp_path / "dutra_feat.npz"
    res = runner.invoke(app, ["data", "features", str(mat), "--out", str(out)])
    assert res.exit_code == 0, res.output
    got = read_recording(out)
    assert got.fs_hz == 100.0 and got.n_channels == 8 and np.all(np.isfinite(got.emg)) and np.all(got.emg >= 0)

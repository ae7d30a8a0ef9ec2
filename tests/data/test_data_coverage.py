"""Coverage of the task by a calibration recording: hand-computed cases, recordings, the CLI, real data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.coverage import block_rms, posture_coverage, range_stats, recording_coverage
from myocollab.data.io import write_recording
from myocollab.data.recording import Recording

runner = CliRunner()


def _rec(n: int, channels: int, angles: np.ndarray | None, seed: int, fs: float = 1000.0, force: bool = True) -> Recording:
    rng = np.random.default_rng(seed)
    return Recording(
        t=np.arange(n) / fs,
        emg=rng.standard_normal((n, channels)) * 0.1,
        fs_hz=fs,
        angles=angles,
        force=rng.standard_normal((n, 3)) if force else None,
        emg_names=tuple(f"ch{i}" for i in range(channels)),
        angle_names=("elbow", "shoulder") if angles is not None else (),
        meta={"source": f"gen{seed}"},
    )


def test_range_stats_hand_computed() -> None:
    calib = np.array([[0.0, 10.0], [1.0, 20.0], [2.0, 30.0]])
    target = np.array([[0.5, 15.0], [3.0, 25.0], [-1.0, 40.0], [1.0, 5.0]])
    st = range_stats(calib, target, ("a", "b"), "deg", quantiles=(0.0, 1.0))
    np.testing.assert_allclose(st.calib_range, [[0, 2], [10, 30]])
    np.testing.assert_allclose(st.target_range, [[-1, 3], [5, 40]])
    np.testing.assert_allclose(st.outside, [0.5, 0.5])  # a: rows 1, 2; b: rows 2, 3
    assert st.outside_any == pytest.approx(0.75)  # rows 1, 2, 3
    with pytest.raises(ValueError, match="columns"):
        range_stats(calib, target[:, :1], ("a", "b"), "deg")


def test_posture_coverage_inside_shifted_and_nearest_distance() -> None:
    g = np.stack(np.meshgrid(np.linspace(0, 90, 31), np.linspace(-20, 20, 21)), axis=-1).reshape(-1, 2)
    same = posture_coverage(g, g[::7], ("elbow", "shoulder"))
    assert same.outside_fraction == 0.0 and same.nearest_deg["max"] == pytest.approx(0.0)
    shifted = posture_coverage(g, g + [100.0, 0.0], ("elbow", "shoulder"), quantiles=(0.0, 1.0))
    assert shifted.outside_fraction == pytest.approx(1.0)
    assert shifted.angles is not None and shifted.angles.outside[1] == 0.0
    # nearest calibration posture of (e + 100, s) is (90, s): 10 .. 100 deg away
    assert shifted.nearest_deg["max"] == pytest.approx(100.0) and shifted.nearest_deg["median"] > 40
    w = shifted.warning(0.2)
    assert w is not None and "100% of the task's samples" in w and "elbow" in w
    assert same.warning(0.2) is None


def test_recordings_any_channel_count_without_angles() -> None:
    calib = _rec(4000, 8, None, 0)
    target = _rec(3000, 8, None, 1)
    rep = recording_coverage(calib, [target])
    assert rep.angles is None and rep.outside_fraction is None and rep.warning() is None
    assert rep.emg is not None and len(rep.emg.names) == 8 and rep.force is not None
    assert any("no joint angles" in n for n in rep.notes)
    md = rep.markdown()
    assert "EMG amplitude" in md and "ch7" in md
    d = rep.to_dict()
    assert d["angles"] is None and set(d["emg_amplitude"]["columns"]) == {f"ch{i}" for i in range(8)}


def test_recordings_with_angles_and_mismatched_targets() -> None:
    t = np.linspace(0, 1, 5000)
    calib = _rec(5000, 3, np.stack([60 + 40 * t, 10 * t], axis=1), 0)
    wide = _rec(5000, 3, np.stack([40 + 80 * t, 10 * t], axis=1), 1)
    rep = recording_coverage(calib, wide)
    assert rep.outside_fraction == pytest.approx(0.5, abs=0.01)  # elbow 40..60 and 100..120 outside
    other = _rec(100, 2, None, 2)
    with pytest.raises(ValueError, match="disagree"):
        recording_coverage(calib, [wide, other])
    rep2 = recording_coverage(calib, [other])
    assert rep2.emg is None and any("channels" in n for n in rep2.notes)


def test_block_rms_of_a_sine() -> None:
    fs = 1000.0
    x = np.sin(2 * np.pi * 50 * np.arange(2000) / fs)[:, None] * 2.0
    np.testing.assert_allclose(block_rms(x, fs), np.sqrt(2.0), rtol=1e-3)


def test_cli_coverage_writes_json_and_figure(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 3000)
    calib = _rec(3000, 6, np.stack([60 + 40 * t, 10 * t], axis=1), 0)
    task = _rec(3000, 6, np.stack([40 + 80 * t, 10 * t], axis=1), 1)
    write_recording(calib, tmp_path / "calib.npz")
    write_recording(task, tmp_path / "task.npz")
    res = runner.invoke(app, ["data", "coverage", str(tmp_path / "calib.npz"), "--against", str(tmp_path / "task.npz"),
                              "--json", str(tmp_path / "cov.json"), "--figure", str(tmp_path / "cov.png")])
    assert res.exit_code == 0, res.output
    assert "warning" in res.output and "outside" in res.output
    doc = json.loads((tmp_path / "cov.json").read_text())
    (rep,) = doc.values()
    assert rep["angles"]["outside_any"] == pytest.approx(0.5, abs=0.01)
    assert (tmp_path / "cov.png").read_bytes()[:4] == b"\x89PNG"
    bad = runner.invoke(app, ["data", "coverage", str(tmp_path / "calib.npz")])
    assert bad.exit_code != 0 and "--against" in bad.output
    missing = runner.invoke(app, ["data", "coverage", str(tmp_path / "calib.npz"), "--against", str(tmp_path / "no.npz"),
                                  "--json", str(tmp_path / "no.json")])
    assert missing.exit_code != 0 and not (tmp_path / "no.json").exists()


def test_cli_coverage_against_the_simulated_task(tmp_path: Path) -> None:
    from myocollab.sim.participant import Participant

    rec = Participant(1).simulate_session(3.0, 1, protocol="free_guiding")
    write_recording(rec, tmp_path / "free.npz")
    res = runner.invoke(app, ["data", "coverage", str(tmp_path / "free.npz"), "--task-participant", "1",
                              "--json", str(tmp_path / "c.json")])
    assert res.exit_code == 0, res.output
    (rep,) = json.loads((tmp_path / "c.json").read_text()).values()
    assert rep["angles"]["outside_any"] > 0.5 and "warning" in res.output  # 3 s near the centre cover little


def test_real_recordings(shared_data: Path) -> None:
    from myocollab.data.realdata import load_dutra_mat, load_jiruifu

    jf = load_jiruifu(shared_data / "jiruifu-noraxon-elbow-angle")  # 3 ch EMG + elbow angle, no force
    half = jf.n_samples // 2
    rep = recording_coverage(jf.slice(0, half), jf.slice(half, jf.n_samples))
    assert rep.angles is not None and 0.0 <= rep.angles.outside_any <= 1.0 and rep.nearest_deg["median"] >= 0
    assert rep.force is None and any("force" in n for n in rep.notes)
    files = sorted((shared_data / "dutra-myo-grasp-fsr").rglob("*.mat"))
    if files:
        d = load_dutra_mat(files[0])  # 8 ch EMG, no angles, grip force
        rep2 = recording_coverage(d.slice(0, d.n_samples // 2), d.slice(d.n_samples // 2, d.n_samples))
        assert rep2.angles is None and rep2.emg is not None and len(rep2.emg.names) == d.n_channels

"""Session re-reference in the force models: same gains for every model, stored with the model, CLI option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from force_testdata import small_feature_config, synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording
from myocollab.data.recording import Recording
from myocollab.force import load_model, make_estimator

FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]
GAINS = np.array([0.6, 1.6, 1.0, 0.8, 1.3, 0.7])


def _scaled(rec: Recording, g: np.ndarray) -> Recording:
    return Recording(t=rec.t, emg=rec.emg * g, fs_hz=rec.fs_hz, angles=rec.angles, force=rec.force, meta=dict(rec.meta))


@pytest.fixture(scope="module")
def fos_and_data() -> tuple[object, Recording]:
    train = synthetic_recording(8, 0)
    est = make_estimator("fos", feature_config=small_feature_config())
    est.fit([train])
    assert est.session_reference_ is None  # nothing stored unless asked for
    est.fit_session_reference(train, 1.0)
    return est, synthetic_recording(4, 1)


def test_electrode_gains_are_undone(fos_and_data: tuple[object, Recording]) -> None:
    est, test = fos_and_data
    shifted = _scaled(test, GAINS)
    mi0 = est.normalised_inputs(test)[0]  # type: ignore[attr-defined]
    mi1 = est.normalised_inputs(shifted)[0]  # type: ignore[attr-defined]
    # the features are homogeneous in the EMG scale, so the estimated gains differ by exactly GAINS
    g0 = est.session_gains(mi0, 1.0)  # type: ignore[attr-defined]
    g1 = est.session_gains(mi1, 1.0)  # type: ignore[attr-defined]
    np.testing.assert_allclose(g1 / g0, GAINS, rtol=1e-9)
    # ... and the re-referenced prediction of the shifted session equals that of the unshifted one
    p0 = est.predict(test, rereference_s=1.0).force  # type: ignore[attr-defined]
    p1 = est.predict(shifted, rereference_s=1.0).force  # type: ignore[attr-defined]
    np.testing.assert_allclose(p1, p0, rtol=1e-8, atol=1e-8)
    raw = est.predict(shifted).force  # type: ignore[attr-defined]
    assert np.abs(raw - p0).max() > 0.1  # without it the shift does change the estimate


def test_stored_reference_round_trips(tmp_path: Path, fos_and_data: tuple[object, Recording]) -> None:
    est, test = fos_and_data
    est.save(tmp_path / "m")  # type: ignore[attr-defined]
    stored = json.loads((tmp_path / "m" / "normaliser.json").read_text())["session_reference"]
    assert stored["n_channels"] == 6 and stored["percentile"] == 50.0 and stored["reference_s"] == 1.0
    back = load_model(tmp_path / "m")
    np.testing.assert_array_equal(back.session_reference_.reference_, est.session_reference_.reference_)  # type: ignore[attr-defined]
    assert back.session_reference_.reference_s_ == 1.0  # type: ignore[attr-defined]
    np.testing.assert_array_equal(back.predict(test, rereference_s=1.0).force,
                                  est.predict(test, rereference_s=1.0).force)  # type: ignore[attr-defined]
    # a model directory from before the session reference still loads; re-referencing it is refused
    del stored
    norms = json.loads((tmp_path / "m" / "normaliser.json").read_text())
    norms.pop("session_reference")
    (tmp_path / "m" / "normaliser.json").write_text(json.dumps(norms))
    old = load_model(tmp_path / "m")
    np.testing.assert_array_equal(old.predict(test).force, est.predict(test).force)  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="no stored session reference"):
        old.predict(test, rereference_s=1.0)


def test_window_errors(fos_and_data: tuple[object, Recording]) -> None:
    est, test = fos_and_data
    short = synthetic_recording(0.5, 1)
    with pytest.raises(ValueError, match="reference_s = 1 s is not shorter than the recording 'synthetic-1'"):
        est.predict(short, rereference_s=1.0)  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="reference_s = 2 s, but the calibration's reference was taken over "
                                         "reference_s = 1 s"):
        est.predict(test, rereference_s=2.0)  # type: ignore[attr-defined]


def test_cli_evaluate_rereference(tmp_path: Path) -> None:
    tr = write_recording(synthetic_recording(6, 0), tmp_path / "train.npz")
    te = write_recording(_scaled(synthetic_recording(3, 1), GAINS), tmp_path / "test.npz")
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--out", str(tmp_path / "m"),
                              "--rereference-s", "1", *FEAT])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(te),
                              "--rereference-s", "1", "--json", str(tmp_path / "ev.json")])
    assert res.exit_code == 0, res.output
    assert "re-referenced on the first 1 s (not scored): gains" in res.output
    doc = json.loads((tmp_path / "ev.json").read_text())
    assert doc["rereference_s"] == 1.0 and len(doc["session_gains"]) == 6
    assert doc["n_scored_steps"] == doc["n_steps"] - 100  # 1 s at the 100 Hz model rate left out
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(te),
                              "--rereference-s", "5"])
    assert res.exit_code != 0 and "reference_s = 5 s, but the calibration's reference" in res.output
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(te),
                              "--rereference-s", "-1"])
    assert res.exit_code != 0 and "--rereference-s must be >= 0" in res.output


def test_compare_scores_both_ways_on_the_same_samples(tmp_path: Path) -> None:
    from myocollab.experiments.force_compare import run_force_compare

    train = synthetic_recording(8, 0)
    test = _scaled(synthetic_recording(4, 1), GAINS)
    res = run_force_compare(train, test, tmp_path / "c", seeds=(0,), models=["fos", "ridge"], figures=False,
                            feature_config=small_feature_config(), rereference_s=1.0)
    for stem in ("table3", "table3_noreref"):
        assert (tmp_path / "c" / f"{stem}.md").is_file()
    rr = res["rereference"]
    assert rr["reference_s"] == 1.0
    np.testing.assert_allclose(rr["gains"]["fos"], rr["gains"]["ridge"], rtol=0)  # the same gains for every model
    m = res["models"]["fos"]
    assert m["summary"]["x"]["mean_error"]["mean"] != m["sets"]["noreref"]["summary"]["x"]["mean_error"]["mean"]
    scored = np.load(tmp_path / "c" / "predictions_fos.npz")["scored"]
    assert scored.sum() == scored.size - 100
    with pytest.raises(ValueError, match="rereference_s must be >= 0"):
        run_force_compare(train, test, tmp_path / "d", seeds=(0,), models=["fos"], figures=False, rereference_s=-1.0)


def test_cli_compare_rereference(tmp_path: Path) -> None:
    tr = write_recording(synthetic_recording(6, 0), tmp_path / "train.npz")
    te = write_recording(_scaled(synthetic_recording(3, 1), GAINS), tmp_path / "test.npz")
    res = CliRunner().invoke(app, ["force", "compare", "--train", str(tr), "--test", str(te), "--models", "fos",
                                   "--seeds", "1", "--rereference-s", "1", "--out", str(tmp_path / "c"), *FEAT])
    assert res.exit_code == 0, res.output
    assert "test without re-reference, scored after its first 1 s" in res.output
    doc = json.loads((tmp_path / "c" / "force_compare.json").read_text())
    assert doc["rereference"]["reference_s"] == 1.0 and len(doc["rereference"]["gains"]["fos"][0]) == 6

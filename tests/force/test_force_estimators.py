"""Estimator behaviour: fit/predict, determinism, resume, bad input, configurable sizes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from force_testdata import TINY, small_feature_config, synthetic_recording

from myocollab.data.recording import Recording
from myocollab.force import MODEL_NAMES, make_estimator
from myocollab.force.metrics import axis_metrics


@pytest.fixture(scope="module")
def train_rec() -> Recording:
    return synthetic_recording(16, 0)


@pytest.fixture(scope="module")
def test_rec() -> Recording:
    return synthetic_recording(5, 1)


def _make(name: str, **kw: object):  # type: ignore[no-untyped-def]
    hp = dict(max_terms=8) if name == "fos" else {} if name == "ridge" else dict(TINY)
    hp.update(kw)
    return make_estimator(name, feature_config=small_feature_config(), **hp)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_model_fits_and_predicts(name: str, train_rec: Recording, test_rec: Recording) -> None:
    est = _make(name).fit([train_rec])
    assert est.is_fitted and est.spec_.n_channels == 6
    pred = est.predict(test_rec)
    assert pred.force.shape == (test_rec.n_samples // 4, 3)
    np.testing.assert_allclose(pred.t, test_rec.t[3::4])
    assert np.all(np.isfinite(pred.force))
    assert est.fit_info_["train_steps"] > est.fit_info_["val_steps"] > 0
    if name == "lstm-only":
        assert est.spec_.angle_names == ()  # angles are excluded by design (section 4.2)
    elif name != "ridge":
        assert len(est.spec_.angle_names) == 4  # every other model reads EMG and angles
    else:
        assert est.spec_.angle_names == train_rec.angle_names


def test_training_reduces_error_on_learnable_data(train_rec: Recording, test_rec: Recording) -> None:
    short = _make("lstm", epochs=1).fit([train_rec]).predict(test_rec)
    longer = _make("lstm", epochs=25, learning_rate=1e-2).fit([train_rec]).predict(test_rec)
    assert test_rec.force is not None
    truth = test_rec.force[3::4]
    e_short = np.mean([m["rmse"] for m in axis_metrics(truth, short.force).values()])
    e_long = np.mean([m["rmse"] for m in axis_metrics(truth, longer.force).values()])
    assert e_long < e_short


def test_same_seed_same_model_other_seed_other_model(train_rec: Recording, test_rec: Recording) -> None:
    before = torch.random.get_rng_state()
    a = _make("aga-tgnn", seed=3).fit([train_rec]).predict(test_rec).force
    b = _make("aga-tgnn", seed=3).fit([train_rec]).predict(test_rec).force
    c = _make("aga-tgnn", seed=4).fit([train_rec]).predict(test_rec).force
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-6
    assert torch.equal(before, torch.random.get_rng_state())  # global RNG untouched


def test_resume_after_interruption_equals_uninterrupted(train_rec: Recording, tmp_path) -> None:  # type: ignore[no-untyped-def]
    full = _make("fixed-tgnn", epochs=4, patience_epochs=50).fit([train_rec])
    _make("fixed-tgnn", epochs=2, patience_epochs=50).fit([train_rec], checkpoint_dir=tmp_path)
    resumed = _make("fixed-tgnn", epochs=4, patience_epochs=50).fit([train_rec], checkpoint_dir=tmp_path, resume=True)
    assert resumed.train_result_ is not None and resumed.train_result_.resumed_from_epoch == 2
    for k, v in full.net_.state_dict().items():
        torch.testing.assert_close(v, resumed.net_.state_dict()[k], rtol=0, atol=0)
    assert len(resumed.fit_info_["history"]) == 4
    # a checkpoint of another run is refused
    with pytest.raises(ValueError, match="another run"):
        _make("fixed-tgnn", epochs=4, hidden_size=9).fit([train_rec], checkpoint_dir=tmp_path, resume=True)


def test_early_stopping_keeps_best_epoch(train_rec: Recording) -> None:
    est = _make("lstm", epochs=40, patience_epochs=2, learning_rate=0.05).fit([train_rec])
    hist = est.fit_info_["history"]
    vals = [h["val_mse"] for h in hist]
    assert est.fit_info_["best_epoch"] == int(np.argmin(vals)) + 1
    if est.fit_info_["stopped_early"]:
        assert len(hist) == est.fit_info_["best_epoch"] + 2


def test_eight_channels_no_angles_one_force_axis() -> None:
    rec = synthetic_recording(12, 2, n_channels=8, n_angles=0, n_forces=1)
    for name in ("aga-tgnn", "deep-lstm", "fos"):
        est = _make(name).fit(rec)
        assert est.spec_.n_angles == 0 and est.spec_.force_names == ("force1",)
        out = est.predict(synthetic_recording(3, 3, n_channels=8, n_angles=0, n_forces=1))
        assert out.force.shape == (300, 1)
    adj = _make("aga-tgnn").fit(rec).adjacency(np.zeros((2, 0)))
    assert adj is not None and adj.shape == (2, 8, 8)
    np.testing.assert_allclose(adj[0], adj[1])  # nothing to attend to: one static graph


def test_adjacency_follows_angles(train_rec: Recording) -> None:
    est = _make("aga-tgnn", epochs=4).fit([train_rec])
    post = np.array([[0.0, 0, 0, 0], [40.0, -30, 20, 10]])
    adj = est.adjacency(post)
    assert adj is not None and adj.shape == (2, 6, 6)
    np.testing.assert_allclose(adj.sum(axis=2), 1.0, atol=1e-12)
    assert _make("lstm").fit([train_rec]).adjacency(post) is None


def test_refuses_other_channels_angles_rate_and_nan(train_rec: Recording, test_rec: Recording) -> None:
    est = _make("aga-tgnn", epochs=1).fit([train_rec])
    other_ch = synthetic_recording(3, 5, n_channels=5)
    with pytest.raises(ValueError, match="EMG channels"):
        est.predict(other_ch)
    no_ang = Recording(t=test_rec.t, emg=test_rec.emg, fs_hz=test_rec.fs_hz)
    with pytest.raises(ValueError, match="no joint angles"):
        est.predict(no_ang)
    other_rate = Recording(t=test_rec.t, emg=test_rec.emg, fs_hz=800.0, angles=test_rec.angles)
    with pytest.raises(ValueError, match="800 Hz"):
        est.predict(other_rate)
    emg = test_rec.emg.copy()
    emg[123, 2] = np.nan
    bad = Recording(t=test_rec.t, emg=emg, fs_hz=test_rec.fs_hz, angles=test_rec.angles)
    with pytest.raises(ValueError, match=r"sample 123 .*'emg3'"):
        est.predict(bad)
    ang = test_rec.angles.copy()
    ang[7, 1] = np.inf
    with pytest.raises(ValueError, match="fewer than one model step"):
        est.predict(test_rec.slice(0, 3))
    with pytest.raises(ValueError, match=r"angles is not finite at sample 7"):
        est.predict(Recording(t=test_rec.t, emg=test_rec.emg, fs_hz=test_rec.fs_hz, angles=ang))


def test_fit_refuses_recording_without_force_and_bad_hyperparameters(test_rec: Recording) -> None:
    no_force = Recording(t=test_rec.t, emg=test_rec.emg, fs_hz=test_rec.fs_hz, angles=test_rec.angles)
    with pytest.raises(ValueError, match="no force"):
        _make("lstm").fit([no_force])
    with pytest.raises(ValueError, match="TrainingConfig.epochs"):
        _make("lstm", epochs=0).fit([test_rec])
    with pytest.raises(ValueError, match="unknown force model"):
        make_estimator("cnn")
    with pytest.raises(TypeError, match="lstm"):
        make_estimator("lstm", not_a_param=1)
    with pytest.raises(RuntimeError, match="not fitted"):
        make_estimator("lstm").predict(test_rec)

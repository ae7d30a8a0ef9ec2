"""aga-tgnn-residual: ridge + AGA-TGNN on the ridge residual (a documented deviation, issue 12)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from force_testdata import TINY, small_feature_config, synthetic_recording
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from myocollab.data.recording import Recording
from myocollab.experiments.force_ensemble import ensemble_factory
from myocollab.force import load_model, make_estimator
from myocollab.force.io import ModelFileError
from myocollab.force.residual import ResidualAGATGNNEstimator, SumForceSource
from myocollab.force.streaming import StreamingForceEstimator
from myocollab.interfaces import ForceSource

NAME = "aga-tgnn-residual"
_CACHE: dict[str, tuple[ResidualAGATGNNEstimator, Recording, Recording]] = {}


def _make(**kw: object) -> ResidualAGATGNNEstimator:
    est = make_estimator(NAME, feature_config=small_feature_config(), **{**TINY, **kw})
    assert isinstance(est, ResidualAGATGNNEstimator)
    return est


def _fitted() -> tuple[ResidualAGATGNNEstimator, Recording, Recording]:
    if "m" not in _CACHE:
        train = synthetic_recording(8, 0)
        _CACHE["m"] = (_make(seed=0).fit([train]), train, synthetic_recording(2.5, 9))
    return _CACHE["m"]


def test_ridge_part_is_the_ridge_model_and_the_estimate_is_ridge_plus_net() -> None:
    est, train, rec = _fitted()
    ridge = make_estimator("ridge", feature_config=small_feature_config()).fit([train])
    # the linear part is exactly the ridge model of the same data (alpha chosen on the same tail)
    assert est.fit_info_["ridge_alpha"] == ridge.fit_info_["alpha"]
    for a, b in zip(est.ridge_.coef_, ridge.coef_, strict=True):
        np.testing.assert_array_equal(a, b)
    total = est.predict(rec).force
    np.testing.assert_allclose(total, ridge.predict(rec).force + est.net_part_.predict(rec).force, atol=1e-12, rtol=0)
    # hand-computed: a network whose head outputs the constant b gives ridge + (b s_r + m_r) s_f in N
    _, s_f = est.scalers_["force"].affine()
    m_r, s_r = est.residual_scaler_.affine()
    b = np.array([0.5, -1.0, 2.0])
    const = copy.deepcopy(est)
    with torch.no_grad():
        const.net_part_.net_.head.weight.zero_()
        const.net_part_.net_.head.bias.copy_(torch.tensor(b, dtype=torch.float32))
    const.net_part_._net64 = None
    const.net_part_._stepper = None
    got = const.predict(rec).force - ridge.predict(rec).force
    want = (b.astype(np.float32).astype(np.float64) * s_r + m_r) * s_f
    np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=1e-9, rtol=0)


def test_network_part_is_trained_on_the_standardised_ridge_residual() -> None:
    est, train, _ = _fitted()
    prepared = _make()._prepare([train])  # the same normalised training / validation stretches
    resid = np.concatenate([f - est.ridge_._predict_normalised(e, a) for e, a, f in prepared.train])
    m, s = est.residual_scaler_.affine()
    np.testing.assert_allclose(m, resid.mean(axis=0), atol=1e-12, rtol=0)
    np.testing.assert_allclose(s, resid.std(axis=0), rtol=1e-9)
    np.testing.assert_allclose(est.fit_info_["residual_std"], s, rtol=0)
    assert est.fit_info_["epochs_run"] == TINY["epochs"] and len(est.fit_info_["history"]) == TINY["epochs"]
    # the sum's validation MSE (normalised force units) is what fit_info_ reports
    val = sum(float(np.sum((est._predict_normalised(e, a) - f) ** 2)) for e, a, f in prepared.val)
    assert est.fit_info_["val_mse_sum"] == pytest.approx(val / sum(f.size for _, _, f in prepared.val), rel=1e-12)


def test_same_seed_same_model_other_seed_other_network_same_ridge() -> None:
    train, rec = synthetic_recording(8, 3), synthetic_recording(2, 4)
    a = _make(seed=5, epochs=1).fit([train])
    b = _make(seed=5, epochs=1).fit([train])
    c = _make(seed=6, epochs=1).fit([train])
    np.testing.assert_array_equal(a.predict(rec).force, b.predict(rec).force)
    assert np.max(np.abs(a.predict(rec).force - c.predict(rec).force)) > 1e-6
    np.testing.assert_array_equal(a.ridge_.predict(rec).force, c.ridge_.predict(rec).force)  # ridge has no seed


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cuts=st.lists(st.integers(min_value=0, max_value=1000), max_size=10), summed=st.booleans())
def test_streaming_equals_batch_for_any_chunking(cuts: list[int], summed: bool) -> None:
    est, _, rec = _fitted()
    s = est.streaming_source() if summed else StreamingForceEstimator(est)
    bounds = [0, *sorted(set(c for c in cuts if 0 < c < rec.n_samples)), rec.n_samples]
    assert rec.angles is not None
    out = np.concatenate([s.update_all(rec.emg[i:j], rec.angles[i:j]) for i, j in zip(bounds[:-1], bounds[1:], strict=True)])
    np.testing.assert_allclose(out, est.predict(rec).force, atol=1e-9, rtol=0)


def test_sum_source_protocol_and_ensemble_factory(tmp_path: Path) -> None:
    est, _, rec = _fitted()
    assert rec.angles is not None
    src = est.streaming_source()
    assert isinstance(src, ForceSource) and src.n_forces == 3
    np.testing.assert_array_equal(src.update(rec.emg[:2], rec.angles[:2]), np.zeros(3))  # no step yet
    first = src.update(rec.emg[2:402], rec.angles[2:402])
    src.reset()
    src.update(rec.emg[:2], rec.angles[:2])
    np.testing.assert_array_equal(src.update(rec.emg[2:402], rec.angles[2:402]), first)
    np.testing.assert_allclose(first, est.predict(rec).force[99], atol=1e-9, rtol=0)  # 402 samples = 100 steps
    path = est.save(tmp_path / "m")
    one = ensemble_factory([path])()  # one residual model: its own summed source
    assert isinstance(one, SumForceSource)
    np.testing.assert_allclose(one.update(rec.emg[:402], rec.angles[:402]), first, atol=1e-12, rtol=0)
    three = ensemble_factory([path, path, path])()
    np.testing.assert_allclose(three.update(rec.emg[:402], rec.angles[:402]), first, atol=1e-12, rtol=0)
    with pytest.raises(ValueError, match="SumForceSource needs at least one"):
        SumForceSource([])
    # members of different widths are refused naming the shapes (not broadcast or numpy's error)
    mixed = SumForceSource([_Fixed([1.0, 2.0, 3.0]), _Fixed([1.0, 2.0])])
    with pytest.raises(ValueError, match=r"different shapes \[\(3,\), \(2,\)\]"):
        mixed.update(rec.emg[:4], rec.angles[:4])
    np.testing.assert_array_equal(SumForceSource([_Fixed([1.0, 2.0]), _Fixed([0.5, -4.0])]).update(rec.emg[:4], None),
                                  [1.5, -2.0])


class _Fixed:
    def __init__(self, v: list[float]) -> None:
        self.v = np.asarray(v)

    def update(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        return self.v


def test_a_loaded_model_streams_as_the_fitted_one(tmp_path: Path) -> None:
    """Load sets the residual normaliser with the (mean, scale) every generic-path step reads."""
    est, _, rec = _fitted()
    back = load_model(est.save(tmp_path / "m"))
    assert isinstance(back, ResidualAGATGNNEstimator)
    for got, want in zip(back._residual_affine, back.residual_scaler_.affine(), strict=True):
        np.testing.assert_array_equal(got, want)
    assert rec.angles is not None
    emg, ang = rec.emg[:1200], rec.angles[:1200]
    np.testing.assert_array_equal(StreamingForceEstimator(back).update_all(emg, ang),
                                  StreamingForceEstimator(est).update_all(emg, ang))


def test_save_load_round_trip_and_corrupted_files(tmp_path: Path) -> None:
    est, _, rec = _fitted()
    path = est.save(tmp_path / "m")
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["model"] == NAME and cfg["hyperparameters"]["ridge_alphas"] == list(est.ridge_alphas)
    assert set(cfg["learned"]) == {"ridge", "net", "residual_scaler"}
    state = torch.load(path / "weights.pt", weights_only=True)
    assert any(k.startswith("ridge.") for k in state) and any(k.startswith("net.") for k in state)
    back = load_model(path)
    assert isinstance(back, ResidualAGATGNNEstimator) and back.get_params() == est.get_params()
    np.testing.assert_array_equal(back.predict(rec).force, est.predict(rec).force)
    # a learned section without the residual normaliser, or a foreign tensor, is refused naming it
    cfg["learned"].pop("residual_scaler")
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ModelFileError, match="residual_scaler"):
        load_model(path)
    path = est.save(tmp_path / "m2")
    torch.save({**state, "extra.w": torch.zeros(2)}, path / "weights.pt")
    with pytest.raises(ModelFileError, match="neither part"):
        load_model(path)


def test_refusals() -> None:
    est, _, rec = _fitted()
    with pytest.raises(TypeError, match="unexpected hyperparameters"):
        make_estimator(NAME, hidden_sise=3)
    with pytest.raises(ValueError, match="alphas must be non-negative"):
        make_estimator(NAME, ridge_alphas=(-1.0,))
    five = Recording(t=rec.t, emg=rec.emg[:, :5], fs_hz=rec.fs_hz, angles=rec.angles, force=rec.force)
    with pytest.raises(ValueError, match="channel"):
        est.predict(five)
    with pytest.raises(ValueError, match="2000 Hz"):
        est.streaming_source(2000.0)
    assert rec.angles is not None
    src = est.streaming_source()
    with pytest.raises(ValueError, match=r"\(m, 6\)"):
        src.update(rec.emg[:10, :5], rec.angles[:10])
    with pytest.raises(ValueError, match="needs joint angles"):
        src.update(rec.emg[:10], None)
    with pytest.raises(RuntimeError, match="not fitted"):
        _make().predict(rec)


def test_onnx_export_refuses_the_residual_model_saying_why(tmp_path: Path) -> None:
    from myocollab.force.export import export_onnx

    est, _, _ = _fitted()
    with pytest.raises(ValueError, match="'aga-tgnn-residual' is not supported") as info:
        export_onnx(est, tmp_path / "m")
    assert "needs none" not in str(info.value)
    assert not (tmp_path / "m").exists()  # nothing written
    with pytest.raises(ValueError, match="'ridge' needs none"):
        export_onnx(est.ridge_, tmp_path / "r")


def test_ridge_part_is_a_plain_ridge_model_with_ridges_own_step() -> None:
    from myocollab.force.fos import RidgeEstimator

    est, _, rec = _fitted()
    assert type(est.ridge_) is RidgeEstimator  # one step for the polynomial: ridge's (force/fos.py)
    _, e, a = est.normalised_inputs(rec)
    lr = est.ridge_.history_len
    for t in (lr - 1, 40, e.shape[0] - 1):
        got, _ = est.ridge_.step_normalised(e[t - lr + 1 : t + 1], a[t - lr + 1 : t + 1], None)
        ref, _ = est.ridge_.step_by_candidate(e[t - lr + 1 : t + 1], a[t - lr + 1 : t + 1], None)
        np.testing.assert_allclose(got, ref, atol=1e-10, rtol=0)


def test_built_only_when_named_not_in_the_default_comparison() -> None:
    from myocollab.force import MODEL_NAMES
    from myocollab.force.registry import ALL_MODEL_NAMES, OPTIONAL_MODELS

    assert NAME in ALL_MODEL_NAMES and NAME in OPTIONAL_MODELS and NAME not in MODEL_NAMES
    assert MODEL_NAMES[0] == "aga-tgnn" and len(MODEL_NAMES) == 8  # the default set is unchanged
    with pytest.raises(ValueError, match="aga-tgnn-residual"):
        make_estimator("aga-tgnn-residul")

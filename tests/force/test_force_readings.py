"""The two readings of AGA-TGNN (issue 12), angle-fed baselines, old model files, rate refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from force_testdata import small_feature_config, synthetic_recording

from myocollab.force import load_model, make_estimator
from myocollab.force.config import NetConfig
from myocollab.force.nets import NumpyStep, build_net
from myocollab.force.streaming import StreamingForceEstimator, streaming_factory

TINY = dict(hidden_size=8, graph_dim=3, aga_hidden=6, epochs=2, window_s=0.5, stride_s=0.5, patience_epochs=5)


def _outputs(arch: str, common: bool) -> np.ndarray:
    """Outputs of an untrained net for the same EMG over 20 random postures."""
    torch.manual_seed(0)
    net = build_net(arch, 4, 3, 2, NetConfig(lag_d1=3, hidden_size=5, graph_dim=2, aga_hidden=4, logit_relu=False))
    step = NumpyStep(net)
    rng = np.random.default_rng(1)
    lag = np.tile(rng.standard_normal(3), (4, 1)) if common else rng.standard_normal((4, 3))
    outs = []
    for _ in range(20):
        ang = rng.standard_normal(3)
        y, _ = step.step(lag, ang, step.init_state())
        outs.append(y)
    return np.asarray(outs)


def test_literal_reading_cannot_see_posture_with_common_mode_emg() -> None:
    # A(theta) is row-stochastic, so A H = H when every channel carries the same amplitudes:
    # the literal AGA-TGNN's output is the same in every posture (to rounding).
    lit = _outputs("aga-tgnn-literal", common=True)
    assert np.ptp(lit, axis=0).max() < 1e-12
    # ... while with the angles in the temporal model it is not
    full = _outputs("aga-tgnn", common=True)
    assert np.ptp(full, axis=0).max() > 1e-3
    # with channel-specific EMG the literal model does depend on the posture (through A)
    assert np.ptp(_outputs("aga-tgnn-literal", common=False), axis=0).max() > 1e-6


def test_lstm_baseline_reads_angles_and_lstm_only_does_not() -> None:
    rec = synthetic_recording(6, 0, n_angles=4)
    cfg = small_feature_config()
    lstm = make_estimator("lstm", feature_config=cfg, **TINY).fit([rec])
    only = make_estimator("lstm-only", feature_config=cfg, **TINY).fit([rec])
    assert lstm.spec_.n_angles == 4 and only.spec_.n_angles == 0
    assert lstm.net_.lstm.input_size == 6 + 4
    lit = make_estimator("aga-tgnn-literal", feature_config=cfg, **TINY).fit([rec])
    full = make_estimator("aga-tgnn", feature_config=cfg, **TINY).fit([rec])
    assert lit.net_.lstm.input_size == 6 * 3 and full.net_.lstm.input_size == 6 * 3 + 4


def test_format1_aga_tgnn_loads_as_the_literal_reading(tmp_path: Path) -> None:
    rec = synthetic_recording(6, 0, n_angles=4)
    lit = make_estimator("aga-tgnn-literal", feature_config=small_feature_config(), **TINY).fit([rec])
    path = lit.save(tmp_path / "old")
    cfg = json.loads((path / "config.json").read_text())
    cfg["format_version"], cfg["model"] = 1, "aga-tgnn"  # as written before the two readings existed
    (path / "config.json").write_text(json.dumps(cfg))
    back = load_model(path)
    assert back.name == "aga-tgnn-literal"
    np.testing.assert_array_equal(back.predict(rec).force, lit.predict(rec).force)


def test_models_refuse_other_rates_channels_and_missing_angles(tmp_path: Path) -> None:
    rec = synthetic_recording(6, 0, n_angles=4)
    est = make_estimator("aga-tgnn", feature_config=small_feature_config(), **TINY).fit([rec])
    fs = est.spec_.fs_hz
    with pytest.raises(ValueError, match=rf"{2 * fs:g} Hz.*{fs:g} Hz"):
        StreamingForceEstimator(est, fs_hz=2 * fs)
    StreamingForceEstimator(est, fs_hz=fs)  # the right rate is accepted
    path = est.save(tmp_path / "m")
    with pytest.raises(ValueError, match=rf"{2 * fs:g} Hz.*{fs:g} Hz"):
        streaming_factory(path, fs_hz=2 * fs)
    assert streaming_factory(path, fs_hz=fs)().spec.fs_hz == fs
    # recordings: another rate, no angles, other channels -- each named with both values
    from dataclasses import replace

    with pytest.raises(ValueError, match=rf"{2 * fs:g} Hz.*{fs:g} Hz"):
        est.predict(replace(rec, fs_hz=2 * fs))
    with pytest.raises(ValueError, match="no joint angles.*elbow"):
        est.predict(replace(rec, angles=None, angle_names=()))
    with pytest.raises(ValueError, match="EMG channels"):
        est.predict(replace(rec, emg_names=tuple(f"x{i}" for i in range(rec.n_channels))))
    s = StreamingForceEstimator(est)
    with pytest.raises(ValueError, match="needs joint angles"):
        s.update(rec.emg[:10], None)
    with pytest.raises(ValueError, match=r"\(m, 6\)"):
        s.update(rec.emg[:10, :5], rec.angles[:10])

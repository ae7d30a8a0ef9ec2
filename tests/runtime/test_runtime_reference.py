"""Live session re-reference (runtime.reference): gains from the live reference movement equal the
offline ones, the re-referenced live estimate equals the offline re-referenced prediction, the
gains are stored in the session log and replayed, and every bad input is refused."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from myocollab.config import FeatureConfig
from myocollab.data.recording import Recording
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ForceConfig, RuntimeConfig
from myocollab.runtime.reference import ReferencedForceSource, check_gains, record_reference, reference_gains
from myocollab.runtime.safety import OperatorStop
from myocollab.runtime.sources import ArraySource, ScriptedSource
from myocollab.signals.features import extract_features

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "force"))
from force_testdata import small_feature_config, synthetic_recording  # noqa: E402

REF_S = 3.0
TRUE_GAINS = np.array([0.6, 1.4, 1.0, 0.8, 1.25, 1.1])


@pytest.mark.parametrize("denoise", [False, True])
def test_features_are_homogeneous_in_the_emg_amplitude(denoise: bool) -> None:
    """What makes dividing the raw EMG by g equal to dividing the features by g (Eq. 1-2 + denoiser)."""
    x = synthetic_recording(4.0, 3, fs_hz=1000.0).emg
    cfg = FeatureConfig(denoise=denoise)
    np.testing.assert_allclose(extract_features(x / TRUE_GAINS, 1000.0, cfg), extract_features(x, 1000.0, cfg) / TRUE_GAINS,
                               rtol=1e-9, atol=1e-15)


def _model(name: str = "fos", with_reference: bool = True):  # type: ignore[no-untyped-def]
    from myocollab.force.registry import make_estimator

    cal = synthetic_recording(12.0, 0)
    est = make_estimator(name, feature_config=small_feature_config(), **({"max_terms": 10} if name == "fos" else {}))
    est.fit([cal])
    if with_reference:
        est.fit_session_reference(cal, REF_S)
    return est


def _session2() -> Recording:
    """A later session that starts with the same reference movement as the calibration (here the
    same activity throughout), with the electrodes placed again: every channel scaled."""
    rec = synthetic_recording(12.0, 0)
    return replace(rec, emg=rec.emg * TRUE_GAINS, meta={"session": "synthetic-later"})


def _live_sources(rec: Recording, clock: FakeClock) -> tuple[ArraySource, ArraySource]:
    return (ArraySource(rec.emg, rec.fs_hz, clock, name="emg"), ArraySource(rec.angles, rec.fs_hz, clock, name="angles"))


def test_live_reference_gains_equal_the_offline_gains() -> None:
    from myocollab.force.pipeline import model_rate_inputs

    est = _model()
    rec = _session2()
    clock = FakeClock(0.0)
    emg, ang = _live_sources(rec, clock)
    seen: list[float] = []
    live = record_reference(emg, ang, clock, REF_S, rec.fs_hz, emg_names=est.spec_.emg_names,
                            angle_names=est.spec_.angle_names, progress=seen.append)
    assert live.n_samples == round((REF_S + 0.1) * rec.fs_hz) and seen[-1] == 1.0
    np.testing.assert_array_equal(live.emg, rec.emg[: live.n_samples])
    g_live = reference_gains(est, live, REF_S)
    g_off = est.session_gains(model_rate_inputs(rec, est.spec_), REF_S)
    np.testing.assert_array_equal(g_live, g_off)
    np.testing.assert_allclose(g_live, TRUE_GAINS, rtol=1e-9)  # the same movement: the placement gains


@pytest.mark.parametrize("name", ["fos", "aga-tgnn"])
def test_re_referenced_live_estimate_equals_offline_re_referenced_prediction(name: str) -> None:
    from myocollab.force.pipeline import model_rate_inputs
    from myocollab.force.streaming import StreamingForceEstimator

    est = _model(name) if name == "fos" else _tiny_aga()
    rec = _session2()
    gains = est.session_gains(model_rate_inputs(rec, est.spec_), REF_S)
    src = ReferencedForceSource(StreamingForceEstimator(est), gains)
    live = np.concatenate([src.inner.update_all(rec.emg[a : a + 37] / src.gains, rec.angles[a : a + 37])  # type: ignore[attr-defined]
                           for a in range(0, rec.n_samples, 37)])
    off = est.predict(rec, rereference_s=REF_S).force
    np.testing.assert_allclose(live, off, atol=1e-5, rtol=0)
    # and the wrapper's own update is exactly the inner estimator on the divided EMG
    src.reset()
    inner = StreamingForceEstimator(est)
    for a in range(0, 800, 50):
        np.testing.assert_array_equal(src.update(rec.emg[a : a + 50], rec.angles[a : a + 50]),
                                      inner.update(rec.emg[a : a + 50] / gains, rec.angles[a : a + 50]))


def _tiny_aga():  # type: ignore[no-untyped-def]
    from force_testdata import TINY

    from myocollab.force.registry import make_estimator

    cal = synthetic_recording(8.0, 0)
    est = make_estimator("aga-tgnn", feature_config=small_feature_config(), **TINY).fit([cal])
    return est.fit_session_reference(cal, REF_S)


def test_open_live_session_measures_gains_stores_them_and_replays(tmp_path: Path) -> None:
    from myocollab.force.io import save_model
    from myocollab.runtime.replay import replay_session
    from myocollab.runtime.session import open_live_session

    est = _model()
    model_dir = save_model(est, tmp_path / "fos")
    rec = _session2()
    clock = FakeClock(0.0)
    emg, ang = _live_sources(rec, clock)
    cfg = RuntimeConfig(emg_fs_hz=rec.fs_hz, force=ForceConfig(kind="model", model_path=str(model_dir)))
    session = open_live_session(cfg, operator=OperatorStop(), clock=clock, record_path=tmp_path / "s.h5",
                                sources={"emg": emg, "angles": ang}, rereference_s=REF_S)
    try:
        assert isinstance(session.loop.force_source, ReferencedForceSource)
        stats = session.loop.run(n_cycles=40, realtime_gc=False)
        assert stats.cycles == 40
    finally:
        session.close()
    from myocollab.force.pipeline import model_rate_inputs
    from myocollab.runtime.recorder import read_session

    stored = read_session(tmp_path / "s.h5").config["force"]["session_gains"]
    np.testing.assert_array_equal(stored, est.session_gains(model_rate_inputs(rec, est.spec_), REF_S))
    res = replay_session(str(tmp_path / "s.h5"))
    assert res.n_cycles == 40 and res.ok(0.0), res.max_abs_diff


def test_refusals(tmp_path: Path) -> None:
    from myocollab.force.io import save_model
    from myocollab.force.streaming import StreamingForceEstimator
    from myocollab.runtime.session import open_live_session

    est = _model(with_reference=False)
    model_dir = save_model(est, tmp_path / "plain")
    rec = _session2()
    clock = FakeClock(0.0)
    emg, ang = _live_sources(rec, clock)
    cfg = RuntimeConfig(emg_fs_hz=rec.fs_hz, force=ForceConfig(kind="model", model_path=str(model_dir)))
    with pytest.raises(ValueError, match="saved without a session reference"):
        open_live_session(cfg, operator=OperatorStop(), clock=clock, sources={"emg": emg, "angles": ang}, rereference_s=REF_S)
    with pytest.raises(ValueError, match="needs a force model"):
        open_live_session(RuntimeConfig(emg_fs_hz=rec.fs_hz), operator=OperatorStop(), clock=clock,
                          sources={"emg": emg, "angles": ang}, rereference_s=REF_S)
    with_gains = replace(cfg, force=replace(cfg.force, session_gains=(1.0,) * 6))
    with pytest.raises(ValueError, match="choose one"):
        open_live_session(with_gains, operator=OperatorStop(), clock=clock, sources={"emg": emg, "angles": ang},
                          rereference_s=REF_S)
    # gains: count, value, kind
    with pytest.raises(ValueError, match="2 gain.s. given but the force model has 6"):
        ReferencedForceSource(StreamingForceEstimator(est), [1.0, 2.0])
    with pytest.raises(ValueError, match="channel 1 has"):
        check_gains([1.0, -2.0], 2)
    with pytest.raises(ValueError, match="session_gains must be finite and > 0; channel 0"):
        ForceConfig(kind="model", model_path="m", session_gains=(float("nan"),))
    with pytest.raises(ValueError, match="needs ForceConfig.kind 'model'"):
        ForceConfig(session_gains=(1.0,))
    with pytest.raises(ValueError, match="list of numbers"):
        ForceConfig(kind="model", model_path="m", session_gains=("a",))  # type: ignore[arg-type]
    from myocollab.runtime.factory import build_force_source

    with pytest.raises(ValueError, match="force.session_gains: 3 gain"):
        build_force_source(ForceConfig(kind="model", model_path=str(model_dir), session_gains=(1.0, 1.0, 1.0)))
    assert ForceConfig(kind="model", model_path="m", session_gains=[1, 2]).session_gains == (1.0, 2.0)  # type: ignore[arg-type]


def test_record_reference_is_bounded_and_validated() -> None:
    clock = FakeClock(0.0)
    silent = ScriptedSource([], 6, "emg")
    with pytest.raises(TimeoutError, match="0 of 3100 EMG samples"):
        record_reference(silent, None, clock, 3.0, 1000.0, timeout_s=0.5)
    assert clock.now() < 1.0  # bounded
    with pytest.raises(ValueError, match="must last > 0 s"):
        record_reference(silent, None, clock, 0.0, 1000.0)
    rec = _session2()
    emg = ArraySource(rec.emg, rec.fs_hz, clock, t0_s=clock.now(), name="emg")
    with pytest.raises(TimeoutError, match="no joint-angle sample"):
        record_reference(emg, ScriptedSource([], 4, "angles"), clock, 1.0, rec.fs_hz)


def test_runtime_run_refuses_a_negative_reference_length() -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["runtime", "run", "--rereference-s", "-1", "--duration", "1", "--no-view"])
    assert res.exit_code != 0 and "--rereference-s must be >= 0" in res.output

"""Streaming equals batch for random chunkings; model files round-trip and refuse bad content; ONNX."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from force_testdata import TINY, small_feature_config, synthetic_recording
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from myocollab.data.recording import Recording
from myocollab.force import ModelFileError, load_model, make_estimator
from myocollab.force.base import ForceEstimator
from myocollab.force.export import OnnxForceModel, export_onnx
from myocollab.force.metrics import axis_metrics
from myocollab.force.streaming import StreamingForceEstimator
from myocollab.interfaces import ForceSource

_CACHE: dict[str, tuple[ForceEstimator, Recording]] = {}


def _fitted(name: str, n_angles: int = 4) -> tuple[ForceEstimator, Recording]:
    key = f"{name}-{n_angles}"
    if key not in _CACHE:
        hp = dict(max_terms=10) if name == "fos" else dict(TINY, num_layers=2 if name == "deep-lstm" else None)
        est = make_estimator(name, feature_config=small_feature_config(), **hp)
        est.fit([synthetic_recording(10, 0, n_angles=n_angles)])
        _CACHE[key] = (est, synthetic_recording(2.5, 9, n_angles=n_angles))
    return _CACHE[key]


def _stream(est: ForceEstimator, rec: Recording, cuts: list[int]) -> np.ndarray:
    s = StreamingForceEstimator(est)
    bounds = [0, *sorted(set(c for c in cuts if 0 < c < rec.n_samples)), rec.n_samples]
    outs = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        outs.append(s.update_all(rec.emg[a:b], None if rec.angles is None else rec.angles[a:b]))
    return np.concatenate(outs)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["aga-tgnn", "fixed-tgnn", "lstm-only", "lstm", "deep-lstm", "fos"]),
    cuts=st.lists(st.integers(min_value=0, max_value=1000), max_size=12),
)
def test_streaming_equals_batch_for_any_chunking(name: str, cuts: list[int]) -> None:
    est, rec = _fitted(name)
    batch = est.predict(rec).force
    stream = _stream(est, rec, cuts)
    assert stream.shape == batch.shape
    np.testing.assert_allclose(stream, batch, atol=1e-5, rtol=0)


@settings(max_examples=4, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=1000), max_size=6))
def test_streaming_equals_batch_without_angles(cuts: list[int]) -> None:
    est, rec = _fitted("aga-tgnn", n_angles=0)
    np.testing.assert_allclose(_stream(est, rec, cuts), est.predict(rec).force, atol=1e-5, rtol=0)


def test_force_source_protocol_reset_and_chunk_errors() -> None:
    est, rec = _fitted("aga-tgnn")
    s = StreamingForceEstimator(est)
    assert isinstance(s, ForceSource)
    np.testing.assert_array_equal(s.update(rec.emg[:2], rec.angles[:2]), np.zeros(3))  # no step yet
    first = s.update(rec.emg[:400], rec.angles[:400])
    s.reset()
    s.update(rec.emg[:2], rec.angles[:2])
    again = s.update(rec.emg[:400], rec.angles[:400])
    np.testing.assert_array_equal(first, again)
    assert s.update(rec.emg[:0], rec.angles[:0]).shape == (3,)
    with pytest.raises(ValueError, match=r"\(m, 6\)"):
        s.update(rec.emg[:10, :5], rec.angles[:10])
    with pytest.raises(ValueError, match="needs joint angles"):
        s.update(rec.emg[:10], None)
    bad = rec.emg[:10].copy()
    bad[4, 0] = np.nan
    with pytest.raises(ValueError, match="sample 4"):
        s.update(bad, rec.angles[:10])
    bad_a = rec.angles[:10].copy()
    bad_a[7, 2] = np.inf
    with pytest.raises(ValueError, match="angles is not finite at sample 7"):
        s.update(rec.emg[:10], bad_a)
    with pytest.raises(ValueError, match=r"angle chunk has shape \(9, 4\)"):
        s.update(rec.emg[:10], rec.angles[:9])


def test_fast_input_path_equals_the_converting_path() -> None:
    """float64 chunks take the compiled check (issue 14); float32, lists and strided views go through
    ``check_chunk``'s conversion; the estimates are the same, the refused chunks leave no trace."""
    est, rec = _fitted("aga-tgnn")
    a, b = StreamingForceEstimator(est), StreamingForceEstimator(est)
    bad = rec.emg[:30].copy()
    bad[3, 1] = np.nan
    for k in range(0, 600, 30):
        e, g = rec.emg[k : k + 30], rec.angles[k : k + 30]
        if k == 300:  # refused by both; the state is untouched
            for s in (a, b):
                with pytest.raises(ValueError):
                    s.update_all(bad, g)
        np.testing.assert_array_equal(
            a.update_all(e, g), b.update_all(np.asfortranarray(e).tolist() if k % 60 else np.asfortranarray(e), g.tolist())
        )


@pytest.mark.parametrize("name", ["aga-tgnn", "fos", "lstm"])
def test_model_directory_round_trip(name: str, tmp_path: Path) -> None:
    est, rec = _fitted(name)
    path = est.save(tmp_path / "m")
    assert {p.name for p in path.iterdir()} == {"config.json", "normaliser.json", "weights.pt", "rig.json"}
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["model"] == name and cfg["spec"]["emg_names"] == list(rec.emg_names)
    assert cfg["spec"]["feature_config"]["rms_window"] == 16 and "torch" in cfg["software"]
    back = load_model(path)
    assert type(back) is type(est)
    np.testing.assert_array_equal(back.predict(rec).force, est.predict(rec).force)
    est.save(path)  # overwriting an existing model directory works
    assert load_model(path).get_params() == est.get_params()


def test_corrupted_and_foreign_model_files_give_clear_errors(tmp_path: Path) -> None:
    est, _ = _fitted("lstm")
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "nope")
    good = est.save(tmp_path / "good")

    def copy(name: str) -> Path:
        d = tmp_path / name
        d.mkdir()
        for f in good.iterdir():
            (d / f.name).write_bytes(f.read_bytes())
        return d

    d = copy("badjson")
    (d / "config.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_model(d)
    d = copy("foreign")
    (d / "config.json").write_text(json.dumps({"format": "keras"}))
    with pytest.raises(ModelFileError, match="not a myocollab force model"):
        load_model(d)
    d = copy("truncated")
    (d / "weights.pt").write_bytes((good / "weights.pt").read_bytes()[:100])
    with pytest.raises(ModelFileError, match="weights.pt"):
        load_model(d)
    d = copy("pickled")
    marker = tmp_path / "executed"

    class Evil:
        def __reduce__(self):  # type: ignore[no-untyped-def]
            return (Path.touch, (marker,))

    with open(d / "weights.pt", "wb") as fh:
        pickle.dump({"x": Evil()}, fh)
    with pytest.raises(ModelFileError, match="weights.pt"):
        load_model(d)
    assert not marker.exists()  # nothing was executed
    d = copy("wrongshape")
    sd = torch.load(good / "weights.pt", weights_only=True)
    sd["head.weight"] = torch.zeros(5, 5)
    torch.save(sd, d / "weights.pt")
    with pytest.raises(ModelFileError, match="head.weight"):
        load_model(d)
    d = copy("badnorm")
    (d / "normaliser.json").write_text(json.dumps({"features": {"width": 6}}))
    with pytest.raises(ModelFileError, match="normaliser"):
        load_model(d)


def test_onnx_export_gives_same_stream(tmp_path: Path) -> None:
    est, rec = _fitted("aga-tgnn")
    out = export_onnx(est, tmp_path / "m")
    assert out.is_file() and (tmp_path / "m" / "config.json").is_file()
    onnx_model = OnnxForceModel.load(tmp_path / "m")
    a = StreamingForceEstimator(est).update_all(rec.emg, rec.angles)
    b = StreamingForceEstimator(onnx_model).update_all(rec.emg, rec.angles)  # type: ignore[arg-type]
    np.testing.assert_allclose(b, a, atol=1e-9)
    with pytest.raises(ValueError, match="neural"):
        export_onnx(_fitted("fos")[0], tmp_path / "f")


def test_axis_metrics_by_hand() -> None:
    y = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    p = np.array([[0.0, 1.0], [2.0, 1.0], [2.0, 1.0], [0.0, 1.0]])
    m = axis_metrics(y, p, names=("a", "b"))
    # errors on a: 0, 1, 0, -3
    assert m["a"]["median_error"] == pytest.approx(0.5)
    assert m["a"]["mean_error"] == pytest.approx(1.0)
    assert m["a"]["max_error"] == pytest.approx(3.0)
    assert m["a"]["rmse"] == pytest.approx(np.sqrt(10 / 4))
    assert m["a"]["r2"] == pytest.approx(1 - 10 / 5)
    assert m["a"]["nrmse"] == pytest.approx(np.sqrt(10 / 4) / 3)
    assert np.isnan(m["b"]["r2"]) and np.isnan(m["b"]["nrmse"])
    assert list(axis_metrics(np.zeros((3, 3)), np.ones((3, 3)))) == ["x", "y", "z"]
    with pytest.raises(ValueError, match="shape"):
        axis_metrics(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        axis_metrics(np.array([np.nan]), np.array([0.0]))


def _stage_by_stage(est: ForceEstimator) -> StreamingForceEstimator:
    """An estimator forced onto the Python stage-by-stage path (the one FOS and ONNX models take)."""
    return StreamingForceEstimator(est, fused=False)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["aga-tgnn", "fixed-tgnn", "lstm-only", "lstm", "deep-lstm"]),
    cuts=st.lists(st.integers(min_value=0, max_value=1000), max_size=12),
)
def test_compiled_chunk_equals_the_stage_by_stage_path_bit_for_bit(name: str, cuts: list[int]) -> None:
    """Issue 14: a neural model's chunk runs in one compiled call (features, decimation,
    normalisers, history, step, de-normalisation); for any chunking it gives the numbers of the
    stage-by-stage path exactly, and the same newest estimate through ``update``."""
    est, rec = _fitted(name)
    fused = StreamingForceEstimator(est)
    assert fused._net is not None
    ref = _stage_by_stage(est)
    bounds = [0, *sorted(set(c for c in cuts if 0 < c < rec.n_samples)), rec.n_samples]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        np.testing.assert_array_equal(fused.update_all(rec.emg[a:b], rec.angles[a:b]), ref.update_all(rec.emg[a:b], rec.angles[a:b]))
        np.testing.assert_array_equal(fused.update(rec.emg[:0], rec.angles[:0]), ref.update(rec.emg[:0], rec.angles[:0]))
    assert fused.steps == ref.steps


def test_compiled_chunk_refuses_overflowing_emg_and_keeps_its_state() -> None:
    """A finite chunk whose features overflow (1e200 mV squared is inf) is refused with the
    features' message; the stream then continues as if the chunk never came."""
    est, rec = _fitted("aga-tgnn")
    a, b = StreamingForceEstimator(est), StreamingForceEstimator(est)
    huge = np.full((15, 6), 1e200)
    got, want = [a.update_all(rec.emg[:95], rec.angles[:95])], [b.update_all(rec.emg[:95], rec.angles[:95])]
    with pytest.raises(ValueError, match="non-finite EMG value; it was discarded"):
        a.update_all(huge, rec.angles[:15])
    got.append(a.update_all(rec.emg[95:400], rec.angles[95:400]))
    want.append(b.update_all(rec.emg[95:400], rec.angles[95:400]))
    np.testing.assert_array_equal(np.concatenate(got), np.concatenate(want))
    assert a.steps == b.steps == 400 // est.spec_.decimation


def test_warm_up_compiles_the_chunk_kernel_once_for_every_input_kind() -> None:
    """After ``warm_up`` the first cycles compile nothing: float64 C-order chunks, Fortran-order,
    read-only and list inputs all reach the one compiled signature; the warm-up leaves no trace."""
    est, rec = _fitted("aga-tgnn")
    s = StreamingForceEstimator(est)
    s.warm_up()
    kernel = s._chunk
    assert len(kernel.signatures) == 1
    fresh = StreamingForceEstimator(est).update_all(rec.emg[:300], rec.angles[:300])
    ro_e, ro_a = rec.emg[:100].copy(), rec.angles[:100].copy()
    ro_e.setflags(write=False)
    ro_a.setflags(write=False)
    parts = [
        s.update_all(ro_e, ro_a),
        s.update_all(np.asfortranarray(rec.emg[100:200]), np.asfortranarray(rec.angles[100:200])),
        s.update_all(rec.emg[200:300].tolist(), rec.angles[200:300].tolist()),
    ]
    np.testing.assert_array_equal(np.concatenate(parts), fresh)
    assert len(kernel.signatures) == 1
    est0, rec0 = _fitted("aga-tgnn", n_angles=0)
    s0 = StreamingForceEstimator(est0)
    s0.warm_up()
    s0.update_all(rec0.emg[:50], None)
    assert len(s0._chunk.signatures) == 1


def test_compiled_chunk_with_the_denoiser_equals_the_stage_by_stage_path() -> None:
    """With the band-pass/notch on, the first chunk of a stream sets the denoiser's steady state
    from its first sample (also when an earlier first chunk was refused), and the features' state
    then lives in the chunk kernel's own buffer: estimates, newest estimate and step counts equal
    the stage-by-stage path's bit for bit, through refusals (NaN, shape), growing chunks, chunks
    shorter than a model step and a reset."""
    from myocollab.config import FeatureConfig

    key = "aga-tgnn-denoise"
    if key not in _CACHE:
        cfg = FeatureConfig(rms_window=16, lpf_zeta=0.05, model_rate_hz=100.0, denoise=True)
        est = make_estimator("aga-tgnn", feature_config=cfg, **TINY)
        est.fit([synthetic_recording(10, 0, n_angles=4)])
        _CACHE[key] = (est, synthetic_recording(2.5, 9, n_angles=4))
    est, rec = _CACHE[key]
    fused, ref = StreamingForceEstimator(est), _stage_by_stage(est)
    assert fused._net is not None and fused._features.denoiser is not None
    bad = rec.emg[:20].copy()
    bad[5, 2] = np.nan
    for s in (fused, ref):  # a refused first chunk leaves the stream unstarted
        with pytest.raises(ValueError, match="sample 5"):
            s.update_all(bad, rec.angles[:20])
        with pytest.raises(ValueError, match="angle chunk has shape"):
            s.update(rec.emg[:20], rec.angles[:19])
        with pytest.raises(ValueError, match="EMG chunk has shape"):  # (before the denoiser reads it)
            s.update(np.ascontiguousarray(rec.emg[:20, :-1]), rec.angles[:20])
    bounds = [0, 3, 7, 100, 101, 450, 1300, rec.n_samples]  # 850 samples: longer than the feature buffer
    for reset_at in (None, 4):
        for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
            if i == reset_at:
                fused.reset()
                ref.reset()
            np.testing.assert_array_equal(fused.update_all(rec.emg[a:b], rec.angles[a:b]),
                                          ref.update_all(rec.emg[a:b], rec.angles[a:b]))
            np.testing.assert_array_equal(fused.update(rec.emg[b:b + 4], rec.angles[b:b + 4]),
                                          ref.update(rec.emg[b:b + 4], rec.angles[b:b + 4]))
            assert fused.steps == ref.steps
        fused.reset()
        ref.reset()


def test_update_returns_a_new_array_each_call() -> None:
    """``update``'s estimate is the caller's: a later call does not overwrite a kept one."""
    est, rec = _fitted("aga-tgnn")
    s = StreamingForceEstimator(est)
    q = est.spec_.decimation  # one model step per chunk
    kept = [s.update(rec.emg[k : k + q], rec.angles[k : k + q]) for k in range(0, 20 * q, q)]
    want = StreamingForceEstimator(est).update_all(rec.emg[: 20 * q], rec.angles[: 20 * q])
    np.testing.assert_array_equal(np.array(kept), want)


@pytest.mark.parametrize("fused", [True, False])
def test_deep_copy_mid_stream_continues_on_its_own_state(fused: bool) -> None:
    """A deep copy of an estimator mid-stream (the runtime copies stages; replay may) continues
    exactly as the original would, its ``update`` returns its own newest estimate and its
    ``reset`` restarts it; the original is not affected by the copy's chunks."""
    import copy

    est, rec = _fitted("aga-tgnn")
    want = StreamingForceEstimator(est).update_all(rec.emg, rec.angles)
    s = StreamingForceEstimator(est, fused=fused)
    head = s.update_all(rec.emg[:700], rec.angles[:700])
    c = copy.deepcopy(s)
    tail = c.update_all(rec.emg[700:], rec.angles[700:])
    np.testing.assert_array_equal(np.concatenate([head, tail]), want)
    np.testing.assert_array_equal(c.update(rec.emg[:0], rec.angles[:0]), want[-1])
    assert c.steps == want.shape[0]
    c.reset()
    np.testing.assert_array_equal(c.update_all(rec.emg, rec.angles), want)
    np.testing.assert_array_equal(s.update_all(rec.emg[700:], rec.angles[700:]), want[head.shape[0]:])


@pytest.mark.parametrize("fused", [True, False])
def test_every_refused_chunk_mid_stream_leaves_the_state_as_before(fused: bool) -> None:
    """Mid-stream, each refusal (NaN EMG, inf angle, wrong width, wrong angle rows, no angles, a
    NaN at the end of a chunk longer than the feature buffer) names the problem, and the stream
    then goes on exactly as one that never saw the refused chunks."""
    est, rec = _fitted("aga-tgnn")
    want = StreamingForceEstimator(est).update_all(rec.emg, rec.angles)
    s = StreamingForceEstimator(est, fused=fused)
    nan_e, inf_a, late = rec.emg[:30].copy(), rec.angles[:30].copy(), rec.emg[:900].copy()
    nan_e[7, 1], inf_a[2, 3], late[899, 5] = np.nan, np.inf, np.nan
    bad = [((nan_e, rec.angles[:30]), "emg is not finite at sample 7"),
           ((rec.emg[:30], inf_a), "angles is not finite at sample 2"),
           ((rec.emg[:30, :5], rec.angles[:30]), r"\(m, 6\)"),
           ((rec.emg[:30], rec.angles[:29]), r"angle chunk has shape \(29, 4\)"),
           ((rec.emg[:30], None), "needs joint angles"),
           ((late, rec.angles[:900]), "emg is not finite at sample 899")]
    got, cuts = [], [0, 1, 2, 13, 77, 78, 300, 420, rec.n_samples]
    for i, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
        if 1 <= i <= len(bad):
            (e, g), msg = bad[i - 1]
            with pytest.raises(ValueError, match=msg):
                s.update_all(e, g)
        got.append(s.update_all(rec.emg[a:b], rec.angles[a:b]))
    np.testing.assert_array_equal(np.concatenate(got), want)
    assert s.steps == want.shape[0]


def test_two_estimators_of_one_model_interleaved_share_no_state() -> None:
    """Two streams of one model, fed chunk by chunk in turn (and a third, stage-by-stage, on the
    same stepper), each equal their run alone; the weight matrices they share are not written."""
    est, rec = _fitted("aga-tgnn")
    other = synthetic_recording(2.5, 3, n_angles=4)
    recs = (rec, other, other)
    alone = [StreamingForceEstimator(est).update_all(r.emg, r.angles) for r in recs]
    streams = [StreamingForceEstimator(est), StreamingForceEstimator(est), _stage_by_stage(est)]
    mats = streams[0]._mats.copy()
    got: list[list[np.ndarray]] = [[], [], []]
    for k in range(0, rec.n_samples, 37):
        for s, r, g in zip(streams, recs, got, strict=True):
            g.append(s.update_all(r.emg[k : k + 37], r.angles[k : k + 37]))
    for g, want in zip(got, alone, strict=True):
        np.testing.assert_array_equal(np.concatenate(g), want)
    assert streams[0]._mats is streams[1]._mats and np.array_equal(streams[1]._mats, mats)


def test_an_empty_chunk_of_the_wrong_width_is_refused_before_the_stream_starts() -> None:
    est, rec = _fitted("aga-tgnn")
    for s in (StreamingForceEstimator(est), _stage_by_stage(est)):
        with pytest.raises(ValueError, match=r"\(m, 6\)"):
            s.update(np.zeros((0, 5)), rec.angles[:0])
        assert s.update_all(rec.emg[:0], rec.angles[:0]).shape == (0, 3)


def test_pack_arrays_round_trips_and_refuses_other_ranks() -> None:
    """The constant arrays of the chunk kernel travel as one buffer: every entry comes back as a
    view with its values and shape (1-3 dimensions, empty ones included)."""
    from myocollab.jit import pack_arrays, view1, view2, view3

    rng = np.random.default_rng(0)
    arrays = [rng.standard_normal(5), rng.standard_normal((3, 4)), np.zeros((0, 0)), rng.standard_normal((2, 3, 4)),
              np.asfortranarray(rng.standard_normal((4, 2))), np.zeros(0)]
    flat, layout = pack_arrays(arrays)
    assert flat.shape == (sum(a.size for a in arrays),) and layout.shape == (6, 4)
    for i, arr in enumerate(arrays):
        v = (view1, view2, view3)[arr.ndim - 1](flat, layout, i)
        assert v.shape == arr.shape
        np.testing.assert_array_equal(v, arr)
        assert tuple(layout[i, 1:]) == (1,) * (3 - arr.ndim) + arr.shape
    with pytest.raises(ValueError, match="1 to 3 dimensions, got shape \\(\\)"):
        pack_arrays([np.float64(1.0)])
    with pytest.raises(ValueError, match="1 to 3 dimensions"):
        pack_arrays([np.zeros((1, 1, 1, 1))])

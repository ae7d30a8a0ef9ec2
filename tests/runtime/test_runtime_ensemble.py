"""The seed ensemble of force models online (issue 12 deviation): ``[force] model_path = "A,B,C"``
is validated, round-trips, streams the mean of its members (equal to the offline
``ensemble_factory`` bit for bit), is rig-checked and re-referenced member by member, and a
session recorded with it replays exactly."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from myocollab.data.recording import Recording
from myocollab.rig import RigMismatch
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ForceConfig, RuntimeConfig, config_from_dict, config_to_json, load_config
from myocollab.runtime.factory import Pipeline, build_force_source, build_pipeline, force_models
from myocollab.runtime.safety import OperatorStop
from myocollab.runtime.sources import ArraySource

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "force"))
from force_testdata import TINY, small_feature_config, synthetic_recording  # noqa: E402

REF_S = 3.0
GAINS = np.array([0.6, 1.4, 1.0, 0.8, 1.25, 1.1])


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Saved models of one 400 Hz calibration: FOS of 4 and 6 terms (``a``, ``b``, one shared
    session reference), ``c`` = ``b`` with a reference over another length, ``plain`` without one,
    ``other`` on 4 EMG channels, and two tiny AGA-TGNN seeds (``aga0``, ``aga1``)."""
    import torch

    from myocollab.force.io import save_model
    from myocollab.force.registry import make_estimator

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("ens")
    cal = synthetic_recording(12.0, 0)
    out: dict[str, Path] = {}

    def fos(terms: int, rec: Recording = cal) -> Any:
        return make_estimator("fos", feature_config=small_feature_config(), max_terms=terms).fit([rec])

    out["a"] = save_model(fos(4).fit_session_reference(cal, REF_S), root / "a")
    out["b"] = save_model(fos(6).fit_session_reference(cal, REF_S), root / "b")
    out["c"] = save_model(fos(6).fit_session_reference(cal, 2.0), root / "c")
    out["plain"] = save_model(fos(6), root / "plain")
    out["other"] = save_model(fos(4, synthetic_recording(12.0, 0, n_channels=4)), root / "other")
    short = synthetic_recording(6.0, 0)
    for s in (0, 1):
        est = make_estimator("aga-tgnn", feature_config=small_feature_config(), **{**TINY, "seed": s}).fit([short])
        out[f"aga{s}"] = save_model(est, root / f"aga{s}")
    return out


def _ens(*paths: Path) -> str:
    return ",".join(str(p) for p in paths)


def _chunks(n: int, seed: int) -> list[tuple[int, int]]:
    """A seeded random chunking of n samples (0 to 60 samples per chunk, empty chunks included)."""
    rng = np.random.default_rng(seed)
    bounds = np.cumsum(rng.integers(0, 61, size=n))
    bounds = np.concatenate([[0], bounds[bounds < n], [n]])
    return list(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))


def _stream(src: Any, rec: Recording, chunks: list[tuple[int, int]]) -> np.ndarray:
    src.reset()
    return np.array([src.update(rec.emg[a:b], rec.angles[a:b]) for a, b in chunks])


# ---------------------------------------------------------------- configuration


def test_model_path_takes_a_comma_separated_ensemble_and_names_the_field_on_bad_values() -> None:
    assert ForceConfig(kind="model", model_path="m").model_paths == ("m",)
    assert ForceConfig(kind="model", model_path=" a , b,c ").model_paths == ("a", "b", "c")
    assert ForceConfig().model_paths == ()
    for bad in ("a,,b", "a,b,", ",a", " , "):
        with pytest.raises(ValueError, match=r"ForceConfig.model_path has an empty member in .*'A,B,C'"):
            ForceConfig(kind="model", model_path=bad)
    with pytest.raises(ValueError, match=r"ForceConfig.model_path must be a string .*got \['a', 'b'\]"):
        ForceConfig(kind="model", model_path=["a", "b"])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="model_path must be set when ForceConfig.kind is 'model'"):
        ForceConfig(kind="model", model_path="  ")
    with pytest.raises(ValueError, match=r"config.force: ForceConfig.model_path has an empty member"):
        config_from_dict({"force": {"kind": "model", "model_path": "a,"}})


def test_old_configs_load_unchanged_and_an_ensemble_round_trips(tmp_path: Path) -> None:
    old = config_from_dict({"force": {"kind": "model", "model_path": "runs/model"}})
    assert old.force.model_path == "runs/model" and old.force.model_paths == ("runs/model",)
    cfg = RuntimeConfig(force=ForceConfig(kind="model", model_path="m/seed0,m/seed1,m/seed2", session_gains=(1.0, 2.0)))
    back = config_from_dict(json.loads(config_to_json(cfg)))
    assert back == cfg and back.force.model_paths == ("m/seed0", "m/seed1", "m/seed2")
    toml = tmp_path / "ens.toml"
    toml.write_text('[force]\nkind = "model"\nmodel_path = "m/seed0,m/seed1,m/seed2"\nsession_gains = [1.0, 2.0]\n')
    assert load_config(toml) == cfg


def test_the_default_files_commented_issue12_keys_are_the_defaults() -> None:
    """Uncommenting the listed estimated-path keys of configs/runtime_default.toml leaves RuntimeConfig()."""
    import re
    import tomllib

    text = (Path(__file__).resolve().parents[2] / "configs" / "runtime_default.toml").read_text()
    keys = ("descent_deadband_n", "deadband_down_n", "policy_damping")
    on = re.sub(rf"^# ({'|'.join(keys)}) = ", r"\1 = ", text, flags=re.M)
    data = tomllib.loads(on)
    assert all(k in data["controller"] for k in keys)
    assert config_from_dict(data) == RuntimeConfig()
    example = re.search(r'^# model_path = "([^"]+)"', text, flags=re.M)
    assert example is not None and ForceConfig(kind="model", model_path=example.group(1)).model_paths == ("A", "B", "C")


# ---------------------------------------------------------------- the ensemble's force


def test_ensemble_streams_the_mean_of_its_members_and_equals_the_offline_factory_bit_for_bit(
    models: dict[str, Path],
) -> None:
    from myocollab.force.ensemble import MeanForceSource, ensemble_factory
    from myocollab.force.streaming import StreamingForceEstimator

    rec = synthetic_recording(3.0, 5)
    for pair in (("a", "b"), ("aga0", "aga1")):
        paths = [models[k] for k in pair]
        src = build_force_source(ForceConfig(kind="model", model_path=_ens(*paths)))
        assert isinstance(src, MeanForceSource) and all(isinstance(s, StreamingForceEstimator) for s in src.sources)
        assert [m.spec_ for m in force_models(src)] == [m.spec_ for m in force_models(src)[:1]] * 2
        offline = ensemble_factory(paths, fs_hz=rec.fs_hz)
        for seed in (0, 1, 2):
            chunks = _chunks(rec.n_samples, seed)
            online = _stream(src, rec, chunks)
            members = [_stream(build_force_source(ForceConfig(kind="model", model_path=str(p))), rec, chunks) for p in paths]
            np.testing.assert_array_equal(online, np.mean(members, axis=0))
            np.testing.assert_array_equal(online, _stream(offline(), rec, chunks))
            assert np.abs(members[0] - members[1]).max() > 1e-3  # the members differ: a real mean


def test_one_path_is_the_single_model(models: dict[str, Path]) -> None:
    from myocollab.force.streaming import StreamingForceEstimator

    rec = synthetic_recording(2.0, 4)
    chunks = _chunks(rec.n_samples, 7)
    one = build_force_source(ForceConfig(kind="model", model_path=f" {models['a']} "))
    assert type(one) is StreamingForceEstimator
    single = build_force_source(ForceConfig(kind="model", model_path=str(models["a"])))
    np.testing.assert_array_equal(_stream(one, rec, chunks), _stream(single, rec, chunks))


def test_members_of_other_inputs_and_missing_members_are_refused_by_name(models: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"force.model_path: .*other has inputs .*an ensemble needs models of one calibration rig"):
        build_force_source(ForceConfig(kind="model", model_path=_ens(models["a"], models["other"])))
    missing = tmp_path / "nope"
    with pytest.raises(FileNotFoundError, match=r"force model not found: .*nope \(force.model_path, member 2 of 3\)"):
        build_force_source(ForceConfig(kind="model", model_path=_ens(models["a"], missing, models["b"])))
    with pytest.raises(FileNotFoundError, match=r"nope \(force.model_path\)"):
        build_force_source(ForceConfig(kind="model", model_path=str(missing)))
    with pytest.raises(ValueError, match="force.session_gains: 2 gain.s. given but the force model has 6"):
        build_force_source(ForceConfig(kind="model", model_path=_ens(models["a"], models["b"]), session_gains=(1.0, 1.0)))
    with pytest.raises(ValueError, match="ForceConfig.model_path has an empty member"):
        build_force_source(ForceConfig(), f"{models['a']},")  # an override (replay --model) is checked the same way


def test_the_rig_check_applies_to_every_member(models: dict[str, Path]) -> None:
    from myocollab.force.ensemble import MeanForceSource
    from myocollab.force.io import load_model
    from myocollab.force.streaming import StreamingForceEstimator
    from myocollab.runtime.factory import build_controller
    from myocollab.runtime.session import check_pipeline_rig

    cfg = RuntimeConfig(emg_fs_hz=400.0)
    ctrl, _ = build_controller(cfg.controller, cfg.cycle_s, cfg.safety.v_max_m_s)
    a, b = load_model(models["a"]), load_model(models["b"])
    b.spec_ = replace(b.spec_, fs_hz=1000.0)  # a member made for another rig (load_members would refuse it too)
    ens = MeanForceSource([StreamingForceEstimator(a), StreamingForceEstimator(b)])
    pipe = Pipeline(ens, ctrl, None, {"force_model": _ens(models["a"], models["b"])})
    with pytest.raises(RigMismatch, match=r"seed ensemble member '.*/b'.*timing.emg_fs_hz: the force model 1000 vs this rig 400"):
        check_pipeline_rig(pipe, cfg.rig())
    check_pipeline_rig(replace(pipe, force_source=MeanForceSource([StreamingForceEstimator(a)] * 2)), cfg.rig())
    # through open_live_session: a 1000 Hz rig refuses the 400 Hz ensemble
    from myocollab.runtime.session import open_live_session

    clock = FakeClock(0.0)
    rec = synthetic_recording(1.0, 0)
    srcs = {"emg": ArraySource(rec.emg, 400.0, clock, name="emg"), "angles": ArraySource(rec.angles, 400.0, clock, name="angles")}
    live = RuntimeConfig(force=ForceConfig(kind="model", model_path=_ens(models["a"], models["b"])))
    with pytest.raises(RigMismatch, match=r"seed ensemble member '.*/a'.*the force model 400 vs this rig 1000"):
        open_live_session(live, operator=OperatorStop(), clock=clock, sources=srcs)


# ---------------------------------------------------------------- re-reference, record and replay


def _session2() -> Recording:
    """A later session with the electrodes placed again (every channel scaled), the same reference movement."""
    rec = synthetic_recording(12.0, 0)
    return replace(rec, emg=rec.emg * GAINS, meta={"session": "synthetic-later"})


def _open(cfg: RuntimeConfig, rec: Recording, path: Path | None, rereference_s: float = 0.0) -> Any:
    from myocollab.runtime.session import open_live_session

    clock = FakeClock(0.0)
    srcs = {"emg": ArraySource(rec.emg, rec.fs_hz, clock, name="emg"),
            "angles": ArraySource(rec.angles, rec.fs_hz, clock, name="angles")}
    return open_live_session(cfg, operator=OperatorStop(), clock=clock, record_path=path, sources=srcs,
                             rereference_s=rereference_s)


def test_re_reference_of_an_ensemble_measures_one_set_of_gains_and_replays(models: dict[str, Path], tmp_path: Path) -> None:
    from myocollab.force.ensemble import MeanForceSource
    from myocollab.force.io import load_model
    from myocollab.force.pipeline import model_rate_inputs
    from myocollab.runtime.recorder import read_session
    from myocollab.runtime.reference import ReferencedForceSource
    from myocollab.runtime.replay import replay_session

    rec = _session2()
    cfg = RuntimeConfig(emg_fs_hz=rec.fs_hz, force=ForceConfig(kind="model", model_path=_ens(models["a"], models["b"])))
    session = _open(cfg, rec, tmp_path / "s.h5", REF_S)
    try:
        src = session.loop.force_source
        assert isinstance(src, ReferencedForceSource) and isinstance(src.inner, MeanForceSource)
        assert session.loop.run(n_cycles=30, realtime_gc=False).cycles == 30
    finally:
        session.close()
    stored = read_session(tmp_path / "s.h5").config["force"]
    assert stored["model_path"] == cfg.force.model_path
    for key in ("a", "b"):  # the members share the reference: each gives these gains
        m = load_model(models[key])
        np.testing.assert_array_equal(stored["session_gains"], m.session_gains(model_rate_inputs(rec, m.spec_), REF_S))
    np.testing.assert_allclose(stored["session_gains"], GAINS, rtol=1e-9)
    # the gains act on the EMG every member reads: the ensemble of the divided EMG, exactly
    g = np.asarray(stored["session_gains"])
    ref = ReferencedForceSource(build_force_source(cfg.force), g)
    plain = build_force_source(cfg.force)
    chunks = _chunks(2000, 3)
    np.testing.assert_array_equal(_stream(ref, rec, chunks), _stream(plain, replace(rec, emg=rec.emg / g), chunks))
    res = replay_session(str(tmp_path / "s.h5"))  # the replay rebuilds the ensemble and its gains
    assert res.n_cycles == 30 and res.ok(0.0), res.max_abs_diff
    assert np.abs(np.array([r.force_n for r in res.records])).max() > 0.1  # a real force went through


def test_re_reference_is_refused_for_members_without_or_with_another_reference(
    models: dict[str, Path], tmp_path: Path
) -> None:
    from myocollab.force.io import load_model, save_model

    rec = _session2()

    def cfg(*paths: Path) -> RuntimeConfig:
        return RuntimeConfig(emg_fs_hz=rec.fs_hz, force=ForceConfig(kind="model", model_path=_ens(*paths)))

    with pytest.raises(ValueError, match=r"the force model '.*/plain' was saved without a session reference"):
        _open(cfg(models["a"], models["plain"]), rec, None, REF_S)
    with pytest.raises(ValueError, match=r"member '.*/c' has another session reference .* than '.*/a'"):
        _open(cfg(models["a"], models["c"]), rec, None, REF_S)
    # the same stored reference but other feature settings (its gains would be measured on other features)
    d = load_model(models["b"])
    d.spec_ = replace(d.spec_, feature_config=replace(d.spec_.feature_config, lpf_zeta=0.06))
    d_path = save_model(d, tmp_path / "d")
    assert load_model(d_path).session_reference_.to_dict() == load_model(models["a"]).session_reference_.to_dict()
    with pytest.raises(ValueError, match=r"member '.*/d' has another session reference or other feature settings"):
        _open(cfg(models["a"], d_path), rec, None, REF_S)


def test_an_ensemble_session_records_and_replays_exactly_also_with_a_model_override(
    models: dict[str, Path], tmp_path: Path
) -> None:
    from myocollab.runtime.replay import replay_session

    rec = synthetic_recording(4.0, 3)
    ens = _ens(models["aga0"], models["aga1"])
    cfg = RuntimeConfig(emg_fs_hz=rec.fs_hz, force=ForceConfig(kind="model", model_path=ens))
    session = _open(cfg, rec, tmp_path / "e.h5")
    try:
        assert session.loop.run(n_cycles=40, realtime_gc=False).cycles == 40
    finally:
        session.close()
    res = replay_session(str(tmp_path / "e.h5"))
    assert res.ok(0.0), res.max_abs_diff
    assert build_pipeline(cfg).description["force_model"] == ens
    swapped = replay_session(str(tmp_path / "e.h5"), _ens(models["aga1"], models["aga0"]))  # the mean is symmetric
    assert swapped.max_abs_diff["force_n"] < 1e-9
    single = replay_session(str(tmp_path / "e.h5"), str(models["aga0"]))  # one member is not the ensemble
    assert single.max_abs_diff["force_n"] > 1e-6
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["runtime", "replay", str(tmp_path / "e.h5"), "--model", ens])
    assert res.exit_code == 0 and "reproduced" in res.output, res.output
    res = CliRunner().invoke(app, ["runtime", "replay", str(tmp_path / "e.h5"), "--model", f"{models['aga0']},"])
    assert res.exit_code != 0 and "ForceConfig.model_path has an empty member" in res.output, res.output


def test_runtime_cli_names_a_bad_ensemble() -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    res = CliRunner().invoke(app, ["runtime", "run", "--model", "a,,b", "--duration", "1", "--no-view", "--record", ""])
    assert res.exit_code != 0 and "--model" in res.output and "empty member" in res.output

"""A seed ensemble of force models in the loop (issue 12 deviation): mean, reset, one-model identity, refusals."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "force"))
from force_testdata import small_feature_config, synthetic_recording  # noqa: E402

from myocollab.force.ensemble import MeanForceSource, ensemble_factory  # noqa: E402


class _Const:
    def __init__(self, v: list[float]) -> None:
        self.v = np.array(v)
        self.resets = 0
        self.calls = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        self.calls += 1
        return self.v


def test_the_experiments_module_re_exports_the_force_layers_ensemble() -> None:
    """One place (force/ensemble.py): the offline callers' import gives the same objects."""
    import myocollab.experiments.force_ensemble as fe
    import myocollab.force as force
    import myocollab.force.ensemble as ens

    assert fe.MeanForceSource is ens.MeanForceSource is force.MeanForceSource
    assert fe.ensemble_factory is ens.ensemble_factory is force.ensemble_factory


def test_mean_of_members_and_reset_reaches_every_member() -> None:
    a, b, c = _Const([1.0, 2.0, 3.0]), _Const([3.0, -2.0, 0.0]), _Const([2.0, 0.0, 6.0])
    src = MeanForceSource([a, b, c])
    np.testing.assert_allclose(src.update(np.zeros((50, 6)), None), [2.0, 0.0, 3.0])
    src.reset()
    assert (a.resets, b.resets, c.resets) == (1, 1, 1) and (a.calls, b.calls, c.calls) == (1, 1, 1)
    with pytest.raises(ValueError, match="different shapes"):
        MeanForceSource([a, _Const([1.0, 2.0])]).update(np.zeros((1, 6)), None)
    with pytest.raises(ValueError, match="at least one"):
        MeanForceSource([])


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from myocollab.force import make_estimator

    root = tmp_path_factory.mktemp("ens")
    out = {}
    for name, terms in (("a", 4), ("b", 6)):
        est = make_estimator("fos", feature_config=small_feature_config(), max_terms=terms)
        out[name] = est.fit([synthetic_recording(6, 0)]).save(root / name)
    other = make_estimator("fos", feature_config=small_feature_config(), max_terms=4)
    out["other"] = other.fit([synthetic_recording(6, 0, n_channels=4)]).save(root / "other")
    return out


def _stream(factory: Any, rec: Any) -> np.ndarray:
    src = factory()
    src.reset()
    step = 40
    return np.array([src.update(rec.emg[i:i + step], rec.angles[i:i + step]) for i in range(0, len(rec.t), step)])


def test_ensemble_streams_the_mean_of_its_members_and_one_model_is_the_plain_factory(models: dict[str, Path]) -> None:
    from myocollab.force.streaming import streaming_factory

    rec = synthetic_recording(3, 5)
    fa, fb = _stream(streaming_factory(models["a"]), rec), _stream(streaming_factory(models["b"]), rec)
    ens = _stream(ensemble_factory([models["a"], models["b"]]), rec)
    np.testing.assert_allclose(ens, (fa + fb) / 2, atol=1e-12)
    assert np.abs(fa - fb).max() > 1e-3  # the members differ, so the mean is a real combination
    np.testing.assert_array_equal(_stream(ensemble_factory([models["a"]]), rec), fa)


def test_ensemble_refuses_models_of_other_inputs_an_empty_list_and_a_rate_mismatch(models: dict[str, Path]) -> None:
    with pytest.raises(ValueError, match="other.*an ensemble needs models of one calibration rig"):
        ensemble_factory([models["a"], models["other"]])
    with pytest.raises(ValueError, match="no model path"):
        ensemble_factory([])
    with pytest.raises(ValueError, match="1000 Hz.*400 Hz"):
        ensemble_factory([models["a"], models["b"]], fs_hz=1000.0)


def test_cli_force_model_takes_an_ensemble_and_names_a_bad_member(models: dict[str, Path], tmp_path: Path) -> None:
    from myocollab.cli.control import _force_source_factory

    fac = _force_source_factory(Path(f"{models['a']},{models['b']}"))
    assert isinstance(fac(), MeanForceSource) and len(fac().sources) == 2
    from typer.testing import CliRunner

    from myocollab.cli import app

    bogus = tmp_path / "nope"
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--force-model",
                                   f"{models['a']},{bogus}"])
    assert res.exit_code == 2 and "--force-model" in res.output and "nope" in res.output
    assert not (tmp_path / "o").exists()


def test_cli_force_model_is_split_as_the_runtimes_model_path(tmp_path: Path) -> None:
    """One split for ``--force-model`` and ``[force] model_path`` (runtime.config.split_model_paths):
    blanks around a path ignored, an empty member refused naming the option (no longer dropped)."""
    from typer.testing import CliRunner

    from myocollab.cli import app
    from myocollab.cli.control import _model_members
    from myocollab.runtime.config import split_model_paths

    assert _model_members(Path(" a/m0 , a/m1")) == [Path("a/m0"), Path("a/m1")]
    assert [str(p) for p in _model_members(Path("a/m0,a/m1"))] == list(split_model_paths("a/m0,a/m1", "x"))
    for bad in ("a,,b", "a,", " , "):
        res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--force-model", bad])
        assert res.exit_code == 2 and f"--force-model has an empty member in {bad!r}" in res.output, res.output
        assert not (tmp_path / "o").exists()


def test_fit_seed_members_keeps_type_hyperparameters_features_and_rig(models: dict[str, Path], tmp_path: Path) -> None:
    from myocollab.data.io import write_recording
    from myocollab.experiments.force_ensemble import fit_seed_members
    from myocollab.force.base import ForceEstimator

    rec = synthetic_recording(6, 0)
    write_recording(rec, tmp_path / "cal.npz")
    paths, secs = fit_seed_members(models["b"], tmp_path / "cal.npz", [3, 4], tmp_path)
    assert [p.name for p in paths] == ["model_seed3", "model_seed4"] and len(secs) == 2 and min(secs) >= 0
    base = ForceEstimator.load(models["b"])
    for p, s in zip(paths, (3, 4), strict=True):
        m = ForceEstimator.load(p)
        assert m.name == base.name and m.get_params() == {**base.get_params(), "seed": s}
        assert m.spec_ == base.spec_ and m.rig_ == base.rig_
    # FOS does not depend on the seed: a member refitted on the same session predicts as the base model
    np.testing.assert_allclose(_stream(ensemble_factory([paths[0]]), rec), _stream(ensemble_factory([models["b"]]), rec),
                               atol=1e-9)


def test_fit_seed_members_trains_on_every_file_of_a_list(models: dict[str, Path], tmp_path: Path) -> None:
    """A calibration with rehearsal trials has two files: a member is trained on both, in order."""
    from myocollab.data.io import write_recording
    from myocollab.experiments.force_ensemble import fit_seed_members
    from myocollab.force import make_estimator
    from myocollab.force.base import ForceEstimator

    recs = [synthetic_recording(6, 0), synthetic_recording(4, 1)]
    files = [tmp_path / "cal.npz", tmp_path / "reh.npz"]
    for r, f in zip(recs, files, strict=True):
        write_recording(r, f)
    (member,), _ = fit_seed_members(models["b"], files, [3], tmp_path)
    base = ForceEstimator.load(models["b"])
    both = make_estimator(base.name, **{**base.get_params(), "seed": 3}, feature_config=base.spec_.feature_config)
    both.fit(recs)
    first_only = make_estimator(base.name, **{**base.get_params(), "seed": 3}, feature_config=base.spec_.feature_config)
    first_only.fit(recs[:1])
    test = synthetic_recording(3, 5)
    got = ForceEstimator.load(member).predict(test).force
    np.testing.assert_allclose(got, both.predict(test).force, atol=1e-9)
    assert np.abs(got - first_only.predict(test).force).max() > 1e-6  # the second file changed the fit


def test_cli_calibration_seeds_is_refused_without_the_calibration_path_or_below_one(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from myocollab.cli import app

    for extra, msg in ((["--calibration-seeds", "0"], "--calibration-seeds must be >= 1"),
                       (["--calibration-seeds", "3"], "needs --force-path estimated without --force-model"),
                       (["--calibration-seeds", "3", "--force-path", "estimated", "--force-model", str(tmp_path)],
                        "needs --force-path estimated without --force-model")):
        res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), *extra])
        assert res.exit_code == 2 and msg in res.output, res.output
    assert not (tmp_path / "o").exists()

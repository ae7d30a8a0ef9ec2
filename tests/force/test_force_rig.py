"""Force-model directories carry the rig they were trained on (issue 13) and refuse another."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from force_testdata import small_feature_config, synthetic_recording

from myocollab.force import make_estimator
from myocollab.force.base import RIG_FILE, ForceEstimator
from myocollab.rig import Rig, RigMismatch, RigNotice


@pytest.fixture(scope="module")
def fos() -> ForceEstimator:
    est = make_estimator("fos", feature_config=small_feature_config(), max_terms=5)
    return est.fit([synthetic_recording(6, 0)])


def _rig_of(est: ForceEstimator, **kw) -> Rig:
    fs = float(est.spec_.fs_hz)
    return Rig.build(emg_fs_hz=fs, angle_fs_hz=fs, model_rate_hz=est.spec_.feature_config.model_rate_hz, **kw)


def test_model_stores_its_rig_and_loads_it_back(fos: ForceEstimator, tmp_path: Path) -> None:
    rig = _rig_of(fos, participant_seed=7, arm="myoarm")
    path = fos.save(tmp_path / "m", rig=rig)
    assert Rig.from_dict(json.loads((path / RIG_FILE).read_text())) == rig
    back = ForceEstimator.load(path, rig=rig)
    assert back.rig_ == rig


def test_model_refuses_a_rig_of_another_emg_rate_naming_both(fos: ForceEstimator, tmp_path: Path) -> None:
    path = fos.save(tmp_path / "m", rig=_rig_of(fos))
    fs = float(fos.spec_.fs_hz)
    other = Rig.build(emg_fs_hz=2 * fs, angle_fs_hz=2 * fs, model_rate_hz=fos.spec_.feature_config.model_rate_hz)
    with pytest.raises(RigMismatch, match=rf"timing.emg_fs_hz: force model .*m {fs:g} vs this rig {2 * fs:g}"):
        ForceEstimator.load(path, rig=other)
    with pytest.raises(RigMismatch, match=rf"the rig given to save\(\) {2 * fs:g} vs the model's input spec {fs:g}"):
        fos.save(tmp_path / "m2", rig=other)


def test_model_written_before_rigs_loads_with_a_notice(fos: ForceEstimator, tmp_path: Path) -> None:
    path = fos.save(tmp_path / "old")
    (path / RIG_FILE).unlink()
    with pytest.warns(RigNotice, match="stores no rig"):
        back = ForceEstimator.load(path, rig=_rig_of(fos))
    assert back.rig_.timing.emg_fs_hz == float(fos.spec_.fs_hz)


def test_inconsistent_rig_file_is_refused(fos: ForceEstimator, tmp_path: Path) -> None:
    path = fos.save(tmp_path / "m")
    d = json.loads((path / RIG_FILE).read_text())
    d["timing"]["model_rate_hz"] = d["timing"]["model_rate_hz"] / 2
    (path / RIG_FILE).write_text(json.dumps(d))
    with pytest.raises(RigMismatch, match="rig.json disagrees with the model"):
        ForceEstimator.load(path)
    (path / RIG_FILE).write_text("{not json")
    with pytest.raises(ValueError, match="rig.json is not valid JSON"):
        ForceEstimator.load(path)

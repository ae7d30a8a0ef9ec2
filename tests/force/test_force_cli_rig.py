"""The rig at the edge (issue 13): `myocollab rig write/show/check` and `force train --rig`."""

from __future__ import annotations

import json
from pathlib import Path

from force_testdata import synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording
from myocollab.rig import Rig

FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]
runner = CliRunner()


def test_rig_write_show_and_refuse_an_invalid_rig(tmp_path: Path) -> None:
    res = runner.invoke(app, ["rig", "write", str(tmp_path / "r.json"), "--arm", "myoarm", "--participant", "3",
                              "--cycle", "0.02"])
    assert res.exit_code == 0, res.output
    rig = Rig.from_json((tmp_path / "r.json").read_text())
    assert rig == Rig.build(participant_seed=3, arm="myoarm", control_cycle_s=0.02)
    res = runner.invoke(app, ["rig", "show", str(tmp_path / "r.json")])
    assert res.exit_code == 0 and "cycle 0.02 s" in res.output and "myoarm" in res.output
    res = runner.invoke(app, ["rig", "write", str(tmp_path / "bad.json"), "--cycle", "0.0505"])
    assert res.exit_code == 2 and "whole number of EMG samples" in res.output and not (tmp_path / "bad.json").exists()
    (tmp_path / "junk.json").write_text("{}")
    res = runner.invoke(app, ["rig", "show", str(tmp_path / "junk.json")])
    assert res.exit_code == 2 and "format" in res.output


def test_force_train_stores_the_rig_and_rig_check_refuses_another(tmp_path: Path) -> None:
    rec = synthetic_recording(6, 0)
    fs = rec.fs_hz
    tr = write_recording(rec, tmp_path / "train.npz")
    Path(tmp_path / "rig.json").write_text(Rig.build(emg_fs_hz=fs, angle_fs_hz=fs, model_rate_hz=50.0,
                                                     participant_seed=4).to_json())
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--out", str(tmp_path / "m"),
                              "--rig", str(tmp_path / "rig.json"), *FEAT])
    assert res.exit_code == 0, res.output
    stored = Rig.from_dict(json.loads((tmp_path / "m" / "rig.json").read_text()))
    assert stored.participant.seed == 4 and stored.timing.model_rate_hz == 50.0
    res = runner.invoke(app, ["rig", "check", str(tmp_path / "m"), "--rig", str(tmp_path / "rig.json")])
    assert res.exit_code == 0 and "force model fits the rig" in res.output
    other = Rig.build(emg_fs_hz=fs, angle_fs_hz=fs, model_rate_hz=fs / 2)
    (tmp_path / "other.json").write_text(other.to_json())
    res = runner.invoke(app, ["rig", "check", str(tmp_path / "m"), "--rig", str(tmp_path / "other.json")])
    assert res.exit_code == 2 and f"timing.model_rate_hz: force model {tmp_path / 'm'} 50 vs this rig {fs / 2:g}" in \
        res.output.replace("\n", "")
    # a recording at another rate than the rig: refused (up-sampling is not safe), nothing written
    slow = Rig.build(emg_fs_hz=2 * fs, angle_fs_hz=2 * fs)
    (tmp_path / "slow.json").write_text(slow.to_json())
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--out", str(tmp_path / "m2"),
                              "--rig", str(tmp_path / "slow.json"), *FEAT])
    assert res.exit_code == 2 and f"{fs:g} vs this rig {2 * fs:g}" in res.output.replace("\n", "")
    assert not (tmp_path / "m2").exists()

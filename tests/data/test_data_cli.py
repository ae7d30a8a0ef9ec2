"""`myocollab data check` and `myocollab data convert`: exit codes and nothing half-written."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import read_recording, write_recording
from myocollab.data.recording import Recording

runner = CliRunner()


def test_check_valid_file_exit_0(sim_recording: Recording, tmp_path: Path) -> None:
    p = write_recording(sim_recording, tmp_path / "r.csv", sidecar=False)
    res = runner.invoke(app, ["data", "check", str(p)])
    assert res.exit_code == 0, res.output
    assert "1000 Hz" in res.output and "valid" in res.output and "shoulder_z" in res.output


def test_check_invalid_file_exit_2_names_column_and_row(tmp_path: Path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("t,emg1\n0,1\n0.001,oops\n0.002,3\n")
    res = runner.invoke(app, ["data", "check", str(p)])
    assert res.exit_code == 2
    out = " ".join(res.output.split())
    assert "column 'emg1'" in out and "row 2" in out and "oops" in out


def test_check_with_columns_and_bad_spec(tmp_path: Path) -> None:
    p = tmp_path / "lab.csv"
    p.write_text("time,a,b\n" + "".join(f"{i / 100!r},{i % 7},{i % 3}\n" for i in range(100)))
    assert runner.invoke(app, ["data", "check", str(p)]).exit_code == 2  # not the contract
    res = runner.invoke(app, ["data", "check", str(p), "--columns", "t=time,emg=a;b"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["data", "check", str(p), "--columns", "t=time,emg=a;b,colour=x"])
    assert res.exit_code == 2 and "unknown role" in res.output


def test_check_demos(tmp_path: Path) -> None:
    p = tmp_path / "d.csv"
    p.write_text("t,fx,fy,fz,vx,vy,vz\n" + "".join(f"{i / 10!r},1,2,3,0.01,0,0\n" for i in range(20)))
    res = runner.invoke(app, ["data", "check", str(p), "--demos"])
    assert res.exit_code == 0, res.output
    p.write_text("t,fx,fy,fz,vx,vy,vz\n0,1,2,3,0,0,0\n0,1,2,3,0,0,0\n")
    assert runner.invoke(app, ["data", "check", str(p), "--demos"]).exit_code == 2


def test_convert_generic_csv_to_native_and_back(tmp_path: Path) -> None:
    src = tmp_path / "lab.csv"
    src.write_text("time,a,b,F\n" + "".join(f"{i / 250!r},{(i * 37) % 11 - 5},{(i * 13) % 7},{i * 0.1!r}\n"
                                            for i in range(250)))
    out = tmp_path / "out" / "lab.npz"
    res = runner.invoke(app, ["data", "convert", str(src), str(out), "--columns", "t=time,emg=a;b,force=F"])
    assert res.exit_code == 0, res.output
    rec = read_recording(out)
    assert rec.emg_names == ("a", "b") and rec.force_names == ("F",) and rec.fs_hz == 250.0
    res = runner.invoke(app, ["data", "convert", str(out), str(tmp_path / "back.csv")])
    assert res.exit_code == 0, res.output
    assert read_recording(tmp_path / "back.csv").equals(rec)


def test_convert_invalid_input_writes_nothing(tmp_path: Path) -> None:
    src = tmp_path / "bad.csv"
    src.write_text("t,emg1\n0,1\n0.001,2\n0.001,3\n")
    out = tmp_path / "x.npz"
    res = runner.invoke(app, ["data", "convert", str(src), str(out)])
    assert res.exit_code == 2 and "repeats the previous time stamp" in res.output
    assert not out.exists() and list(tmp_path.iterdir()) == [src]
    assert runner.invoke(app, ["data", "convert", str(src), str(out), "--format", "nope"]).exit_code == 2


@pytest.mark.realdata
def test_convert_shared_datasets(shared_data: Path, tmp_path: Path) -> None:
    dutra = shared_data / "dutra-myo-grasp-fsr/EMG_Data_and_Force_signals/EMG_force_datalog/recording_force_v5.mat"
    res = runner.invoke(app, ["data", "convert", str(dutra), str(tmp_path / "v5.h5"), "--format", "dutra"])
    assert res.exit_code == 0, res.output
    assert read_recording(tmp_path / "v5.h5").units["force"] == "N"
    res = runner.invoke(app, ["data", "convert", str(shared_data / "jiruifu-noraxon-elbow-angle"),
                              str(tmp_path / "j.csv")])
    assert res.exit_code == 0, res.output
    assert read_recording(tmp_path / "j.csv").angle_names == ("elbow",)
    res = runner.invoke(app, ["data", "check", str(shared_data / "atusa-myo-grip-ati/Dataset/Raw/02.csv")])
    assert res.exit_code == 0 and "counts" in res.output


def test_check_xdf(tmp_path: Path) -> None:
    import numpy as np

    from myocollab.data.xdf import XdfStream, write_xdf

    t = np.arange(2000) / 1000.0
    write_xdf([XdfStream("emg", "EMG", t, np.random.default_rng(0).normal(size=(2000, 3)), 1000.0,
                         units=["mV"] * 3)], tmp_path / "s.xdf")
    res = runner.invoke(app, ["data", "check", str(tmp_path / "s.xdf")])
    assert res.exit_code == 0, res.output
    assert "3 channel(s)" in res.output

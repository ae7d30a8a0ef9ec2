"""Readers and writers: exact round trips through every format, atomic writes, XDF import."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from myocollab.data.columns import ColumnMap
from myocollab.data.io import read_any, read_recording, sidecar_path, write_recording
from myocollab.data.recording import Recording
from myocollab.data.validate import RecordingError, ValidationConfig
from myocollab.data.xdf import XdfStream, read_xdf, write_xdf

CONTRACT = "t,emg1,emg2,emg3,emg4,emg5,emg6,elbow,shoulder_x,shoulder_y,shoulder_z,fx,fy,fz"


def _exact(a: Recording, b: Recording) -> None:
    assert np.array_equal(a.t, b.t)
    assert np.array_equal(a.emg, b.emg)
    assert (a.angles is None and b.angles is None) or np.array_equal(a.angles, b.angles)  # type: ignore[arg-type]
    assert (a.force is None and b.force is None) or np.array_equal(a.force, b.force)  # type: ignore[arg-type]
    assert a.fs_hz == b.fs_hz
    assert (a.emg_names, a.angle_names, a.force_names) == (b.emg_names, b.angle_names, b.force_names)


@pytest.mark.parametrize("ext", ["csv", "npz", "h5", "hdf5"])
def test_sim_shaped_recording_round_trips_exactly(sim_recording: Recording, tmp_path: Path, ext: str) -> None:
    p = write_recording(sim_recording, tmp_path / f"rec.{ext}")
    back = read_recording(p)
    _exact(back, sim_recording)
    assert back.equals(sim_recording)  # units and metadata too (CSV through its sidecar)
    assert back.fs_hz == 1000.0 and back.n_channels == 6


def test_csv_without_sidecar_keeps_arrays_and_contract_header(sim_recording: Recording, tmp_path: Path) -> None:
    p = write_recording(sim_recording, tmp_path / "rec.csv", sidecar=False)
    assert not sidecar_path(p).exists()
    assert p.read_text().splitlines()[0] == CONTRACT
    back = read_recording(p)
    _exact(back, sim_recording)  # values written with shortest repr: exact
    assert back.units == {"emg": "mV", "angles": "deg", "force": "N", "t": "s"}
    assert back.meta["source"] == str(p)


def test_csv_rate_inferred_exactly_for_common_rates(recording_factory: Callable[..., Recording], tmp_path: Path) -> None:
    for fs in (200.0, 1000.0, 1024.0, 2000.0, 2048.0, 100.0):
        rec = recording_factory(n=500, fs_hz=fs)
        back = read_recording(write_recording(rec, tmp_path / "r.csv", sidecar=False))
        assert back.fs_hz == fs


@pytest.mark.parametrize("ext", ["csv", "npz", "h5"])
@pytest.mark.parametrize(("n_emg", "angles", "force"), [(1, False, False), (8, False, True), (3, True, False)])
def test_any_channel_count_and_optional_streams(
    recording_factory: Callable[..., Recording], tmp_path: Path, ext: str, n_emg: int, angles: bool, force: bool
) -> None:
    rec = recording_factory(n=300, n_emg=n_emg, angles=angles, force=force)
    back = read_recording(write_recording(rec, tmp_path / f"r.{ext}"))
    assert back.equals(rec)


def test_native_keeps_custom_names_units_and_metadata(tmp_path: Path) -> None:
    n = 100
    rec = Recording(t=np.arange(n) / 200.0, emg=np.random.default_rng(1).normal(size=(n, 2)), fs_hz=200.0,
                    force=np.linspace(0, 1, n), emg_names=("biceps", "triceps"), force_names=("grip",),
                    units={"emg": "a.u.", "force": "a.u.", "t": "s"}, meta={"note": "ü", "nested": {"a": [1, 2]}})
    for ext in ("npz", "h5", "csv"):
        back = read_recording(write_recording(rec, tmp_path / f"r.{ext}"))
        assert back.equals(rec), ext
    with np.load(tmp_path / "r.npz", allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
    assert header["schema_version"] == 1 and header["format"] == "myocollab.recording"


def test_generic_csv_through_a_column_map(tmp_path: Path) -> None:
    p = tmp_path / "lab.csv"
    rows = ["time,ch1,ch2,marker,Fz"] + [f"{i / 500!r},{i * 0.01!r},{-i * 0.02!r},0,{i * 0.5!r}" for i in range(50)]
    p.write_text("\n".join(rows) + "\n")
    rec = read_recording(p, ColumnMap.parse("t=time,emg=ch1;ch2,force=Fz"))
    assert rec.emg_names == ("ch1", "ch2") and rec.force_names == ("Fz",) and rec.angles is None
    assert rec.fs_hz == 500.0
    assert np.array_equal(rec.force[:, 0], np.arange(50) * 0.5)  # type: ignore[index]
    assert any("'marker'" in w and "ignored" in w for w in rec.meta["warnings"])
    # no time column: the clock comes from fs_hz
    rec2 = read_recording(p, ColumnMap.parse("t=,fs_hz=250,emg=ch1;ch2;marker"))
    assert rec2.fs_hz == 250.0 and np.allclose(rec2.t, np.arange(50) / 250.0)
    assert any("'marker'" in w and "flat" in w for w in rec2.meta["warnings"])  # marker is constant
    np.savez(tmp_path / "x.npz", a=np.zeros(2))
    with pytest.raises(RecordingError, match="applies to CSV files only"):
        read_recording(tmp_path / "x.npz", ColumnMap.default())


def test_failed_write_leaves_no_file_and_keeps_the_old_one(sim_recording: Recording, tmp_path: Path) -> None:
    bad_meta = sim_recording.with_meta(callback=object())
    for ext in ("npz", "h5", "csv"):
        p = tmp_path / f"r.{ext}"
        with pytest.raises(ValueError, match="JSON"):
            write_recording(bad_meta, p)
        assert not p.exists() and not sidecar_path(p).exists()
        write_recording(sim_recording, p)
        before = p.read_bytes()
        with pytest.raises(ValueError):
            write_recording(bad_meta, p)
        assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["r.csv", "r.csv.json", "r.h5", "r.npz"]  # no temp files left


def test_writer_refuses_invalid_recordings(sim_recording: Recording, tmp_path: Path) -> None:
    emg = sim_recording.emg.copy()
    emg[5, 2] = np.nan
    bad = Recording(t=sim_recording.t, emg=emg, fs_hz=1000.0)
    with pytest.raises(RecordingError, match="NaN"):
        write_recording(bad, tmp_path / "r.npz")
    assert not (tmp_path / "r.npz").exists()
    with pytest.raises(RecordingError, match="cannot write format"):
        write_recording(sim_recording, tmp_path / "r.xdf")


def test_native_reader_rejects_foreign_and_newer_files(sim_recording: Recording, tmp_path: Path) -> None:
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    with pytest.raises(RecordingError, match="no 'header'"):
        read_recording(tmp_path / "foreign.npz")
    p = write_recording(sim_recording, tmp_path / "r.npz")
    with np.load(p, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    header["schema_version"] = 99
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "new.npz", **arrays)
    with pytest.raises(RecordingError, match="newer"):
        read_recording(tmp_path / "new.npz")
    (tmp_path / "r.txt").write_text("x")
    with pytest.raises(RecordingError, match="unknown recording format"):
        read_recording(tmp_path / "r.txt")
    with pytest.raises(RecordingError, match="file not found"):
        read_recording(tmp_path / "absent.csv")


def test_read_any_dispatch(sim_recording: Recording, tmp_path: Path) -> None:
    p = write_recording(sim_recording, tmp_path / "r.h5")
    assert read_any(p).equals(sim_recording)
    with pytest.raises(RecordingError, match="expects a"):
        read_any(p, "npz")
    with pytest.raises(RecordingError, match="unknown format"):
        read_any(p, "matlab")


# ---------------------------------------------------------------------------- XDF
def _xdf(tmp_path: Path, *, emg_unit: str = "uV", jitter: float = 0.0) -> tuple[Path, dict[str, np.ndarray]]:
    rng = np.random.default_rng(3)
    fs = 1000.0
    t_e = 5000.0 + np.arange(3000) / fs + rng.normal(size=3000) * jitter
    emg_uv = rng.normal(size=(3000, 4)) * 100.0
    t_a = 5000.0 + 0.0123 + np.arange(280) / 100.0  # 100 Hz angles, starting a bit later
    ang = np.stack([30 * np.sin(2 * np.pi * 0.5 * t_a), 10 * np.cos(2 * np.pi * 0.5 * t_a)], axis=1)
    t_f = 5000.0 + np.arange(6000) / 2000.0  # 2 kHz force with 6 channels (wrench)
    wrench = np.stack([np.sin(2 * np.pi * 1.0 * t_f) * k for k in range(1, 7)], axis=1)
    p = tmp_path / "session.xdf"
    write_xdf([
        XdfStream("Delsys", "EMG", t_e, emg_uv, fs, labels=[f"m{i}" for i in range(4)], units=[emg_unit] * 4),
        XdfStream("gonio angles", "MoCap", t_a, ang, 100.0, labels=["elbow", "wrist"], units=["deg", "deg"]),
        XdfStream("ati", "Wrench", t_f, wrench, 2000.0, labels=["fx", "fy", "fz", "tx", "ty", "tz"],
                  units=["N", "N", "N", "Nm", "Nm", "Nm"]),
        XdfStream("markers", "Markers", np.array([5000.5, 5001.0]), np.zeros((2, 1)), 0.0),
    ], p)
    return p, {"t_e": t_e, "emg_uv": emg_uv, "t_a": t_a, "t_f": t_f}


def test_xdf_streams_at_three_rates_align_onto_the_emg_clock(tmp_path: Path) -> None:
    p, truth = _xdf(tmp_path)
    rec = read_recording(p)
    assert rec.fs_hz == 1000.0
    assert rec.emg_names == ("m0", "m1", "m2", "m3") and rec.angle_names == ("elbow", "wrist")
    assert rec.force_names == ("fx", "fy", "fz")
    assert rec.meta["xdf_streams"] == {"emg": "Delsys", "angles": "gonio angles", "force": "ati"}
    t_abs = rec.t + rec.meta["xdf_t0_s"]
    # cropped to the span of all streams (angles start 12.3 ms late and end earliest)
    assert t_abs[0] >= truth["t_a"][0] and t_abs[-1] <= truth["t_a"][-1]
    keep = int(np.argmin(np.abs(truth["t_e"] - t_abs[0])))
    assert np.allclose(rec.emg, truth["emg_uv"][keep : keep + rec.n_samples] / 1000.0)  # uV -> mV
    assert np.allclose(rec.angles[:, 0], 30 * np.sin(2 * np.pi * 0.5 * t_abs), atol=0.02)  # type: ignore[index]
    # force: 2 kHz -> 1 kHz, anti-aliased; a 1 Hz sine passes unchanged
    assert np.allclose(rec.force[:, 2], 3 * np.sin(2 * np.pi * t_abs), atol=1e-3)  # type: ignore[index]
    assert any("outside the span" in w for w in rec.meta["warnings"])


def test_xdf_errors(tmp_path: Path) -> None:
    p, _ = _xdf(tmp_path, emg_unit="furlongs")
    with pytest.raises(RecordingError, match="EMG unit 'furlongs'"):
        read_xdf(p)
    p2 = tmp_path / "noemg.xdf"
    write_xdf([XdfStream("ati", "Force", np.arange(10) / 10.0, np.zeros((10, 3)), 10.0)], p2)
    with pytest.raises(RecordingError, match="no EMG stream"):
        read_xdf(p2)
    with pytest.raises(RecordingError, match="no stream named"):
        read_xdf(p, emg="nope")
    (tmp_path / "junk.xdf").write_bytes(b"not an xdf")
    with pytest.raises(RecordingError, match="cannot read XDF"):
        read_xdf(tmp_path / "junk.xdf")


def _emg_only(tmp_path: Path, t: np.ndarray) -> Path:
    p = tmp_path / "e.xdf"
    x = np.random.default_rng(0).normal(size=(t.size, 2))
    write_xdf([XdfStream("emg", "EMG", t, x, 1000.0, units=["mV", "mV"])], p)
    return p


def test_xdf_emg_break_is_a_gap_error(tmp_path: Path) -> None:
    t = np.concatenate([np.arange(2000), np.arange(3200, 4000)]) / 1000.0  # 1.2 s of samples missing
    with pytest.raises(RecordingError, match="gap"):
        read_xdf(_emg_only(tmp_path, t))
    # a tighter break threshold also catches a 100-sample gap
    t = np.concatenate([np.arange(2000), np.arange(2100, 3000)]) / 1000.0
    with pytest.raises(RecordingError, match="gap"):
        read_xdf(_emg_only(tmp_path, t), break_threshold_s=0.0, break_threshold_samples=1.5)


def test_xdf_short_gap_is_a_rate_warning_and_jitter_is_removed(tmp_path: Path) -> None:
    t = np.concatenate([np.arange(2000), np.arange(2100, 3000)]) / 1000.0
    rec = read_xdf(_emg_only(tmp_path, t))
    assert any("stored rate 1000 Hz differs" in w for w in rec.meta["warnings"])
    jitter = np.random.default_rng(5).uniform(-0.4e-3, 0.4e-3, size=3000)  # +-40 % of a period
    rec = read_xdf(_emg_only(tmp_path, np.arange(3000) / 1000.0 + jitter))
    assert rec.meta["warnings"] == [] and rec.fs_hz == 1000.0
    assert np.allclose(np.diff(rec.t), 1e-3, atol=1e-6)


def test_csv_of_named_channels_keeps_the_contract_header(sim_recording: Recording, tmp_path: Path) -> None:
    from dataclasses import replace

    from myocollab.config import MUSCLE_NAMES

    named = replace(sim_recording, emg_names=MUSCLE_NAMES)  # as the simulated participant names them
    p = write_recording(named, tmp_path / "r.csv")
    assert p.read_text().splitlines()[0] == CONTRACT
    assert read_recording(p).equals(named)  # names back through the sidecar
    sidecar_path(p).unlink()
    plain = read_recording(p)
    assert plain.emg_names[0] == "emg1" and np.array_equal(plain.emg, named.emg)


def test_interrupted_write_leaves_no_partial_file(sim_recording: Recording, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import myocollab.data.io as io_mod

    def broken(rec: Recording, tmp: Path) -> None:
        tmp.write_bytes(b"half a file")
        raise OSError("disk full")

    p = tmp_path / "r.npz"
    write_recording(sim_recording, p)
    good = p.read_bytes()
    monkeypatch.setattr(io_mod, "_write_npz", broken)
    with pytest.raises(OSError, match="disk full"):
        write_recording(sim_recording, p)
    assert p.read_bytes() == good and sorted(os.listdir(tmp_path)) == ["r.npz"]


@settings(max_examples=25, deadline=None)
@given(data=hnp.arrays(np.float64, st.tuples(st.integers(2, 40), st.integers(1, 5)),
                       elements=st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e300,
                                          max_value=1e300)))
def test_csv_round_trip_is_bit_exact_for_any_finite_values(data: np.ndarray) -> None:
    import tempfile

    n = data.shape[0]
    rec = Recording(t=np.arange(n) / 1000.0, emg=data, fs_hz=1000.0, units={"emg": "a.u.", "t": "s"})
    with tempfile.TemporaryDirectory() as d:
        back = read_recording(write_recording(rec, Path(d) / "r.csv", validate=False, sidecar=False),
                              tolerances=ValidationConfig(clip_fraction=1.0))
    assert np.array_equal(back.emg, data) and np.array_equal(back.t, rec.t)

"""One test per validation rule: each error names file, column and row; warnings are kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from myocollab.data.columns import ColumnMap
from myocollab.data.io import read_recording
from myocollab.data.recording import Recording
from myocollab.data.validate import RecordingError, ValidationConfig, validate_recording

HEADER = "t,emg1,emg2,emg3,fx,fy,fz"


def _rows(n: int = 200, fs: float = 1000.0, seed: int = 0) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    return [[i / fs, *rng.normal(size=3).tolist(), 1.0 + i * 0.01, -2.0, 3.0] for i in range(n)]


def _write(tmp_path: Path, rows: list[list[object]], header: str = HEADER, tail: str = "\n") -> Path:
    p = tmp_path / "rec.csv"
    p.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + tail)
    return p


def _err(p: Path, columns: ColumnMap | None = None, **kw: object) -> RecordingError:
    with pytest.raises(RecordingError) as info:
        read_recording(p, columns, **kw)  # type: ignore[arg-type]
    assert str(p) in str(info.value)
    return info.value


def test_valid_file_has_no_warnings(tmp_path: Path) -> None:
    rec = read_recording(_write(tmp_path, _rows()))
    assert rec.meta["warnings"] == [] and rec.n_channels == 3 and rec.fs_hz == 1000.0


# ---------------------------------------------------------------------------- table errors
def test_error_missing_column(tmp_path: Path) -> None:
    p = _write(tmp_path, [r[:6] for r in _rows()], header="t,emg1,emg2,emg3,fx,fy")
    e = _err(p)
    assert "missing force column(s) fz" in str(e)
    e = _err(p, ColumnMap.parse("emg=emg1;emg2;emg9"))
    assert e.column == "emg9" and "missing column" in str(e)


def test_error_extra_column_in_contract_mode_and_warning_with_a_map(tmp_path: Path) -> None:
    p = _write(tmp_path, [[*r, 0] for r in _rows()], header=HEADER + ",marker")
    e = _err(p)
    assert e.column == "marker" and "--columns" in str(e)
    rec = read_recording(p, ColumnMap.parse("emg=emg1;emg2;emg3,force=fx;fy;fz"))
    assert any("'marker' not mapped, ignored" in w for w in rec.meta["warnings"])


def test_error_duplicate_column(tmp_path: Path) -> None:
    p = _write(tmp_path, _rows(), header="t,emg1,emg2,emg2,fx,fy,fz")
    e = _err(p)
    assert e.column == "emg2" and "duplicate" in str(e) and e.line == 1


def test_error_non_numeric_cell_names_row_and_column(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[41][2] = "12,5".replace(",", ";")  # a stray decimal-comma value
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row, e.line) == ("emg2", 42, 43)
    assert "'12;5' is not a number" in str(e)


def test_error_empty_cell(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[9][5] = ""
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("fy", 10) and "empty cell" in str(e)


def test_error_nan(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[100][1] = "nan"
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row, e.line) == ("emg1", 101, 102) and "NaN" in str(e)
    assert e.time_s == pytest.approx(0.1)


def test_error_inf(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[7][4] = "-inf"
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("fx", 8) and "infinite" in str(e)


def test_error_time_goes_backwards(tmp_path: Path) -> None:
    rows = _rows()
    rows[50][0], rows[51][0] = rows[51][0], rows[50][0]
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("t", 52) and "goes back in time" in str(e)


def test_error_repeated_timestamp(tmp_path: Path) -> None:
    rows = _rows()
    rows[30][0] = rows[29][0]
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("t", 31) and "repeats the previous time stamp" in str(e)


def test_error_gap_dropped_samples(tmp_path: Path) -> None:
    rows = _rows()
    del rows[120:125]  # 5 dropped samples
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("t", 121) and "gap" in str(e) and "5 dropped" in str(e)
    # a looser tolerance accepts it (then only jitter is reported)
    rec = read_recording(tmp_path / "rec.csv", tolerances=ValidationConfig(max_gap_factor=10.0))
    assert any("jitter" in w for w in rec.meta["warnings"])


def test_warning_rate_jitter(tmp_path: Path) -> None:
    rows = _rows()
    for i in range(1, len(rows), 2):
        rows[i][0] += 0.0002  # +-20 % jitter around 1 ms
    rec = read_recording(_write(tmp_path, rows))
    assert rec.fs_hz == pytest.approx(1000.0, rel=2e-3)
    assert any("jitter" in w for w in rec.meta["warnings"])


def test_error_absurd_force(tmp_path: Path) -> None:
    rows = _rows()
    rows[60][6] = 812.0
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("fz", 61) and "500" in str(e)


def test_error_absurd_angle(tmp_path: Path) -> None:
    header = "t,emg1,elbow,shoulder_x,shoulder_y,shoulder_z"
    rows = [[i / 100.0, float(np.sin(i)), 30.0, 0.0, 0.0, 0.0] for i in range(100)]
    rows[3][2] = 1800.0  # radians*? no: a units slip
    e = _err(_write(tmp_path, rows, header=header))  # type: ignore[arg-type]
    assert (e.column, e.row) == ("elbow", 4) and "360" in str(e)


def test_error_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "rec.csv"
    p.write_text("")
    assert "empty file" in str(_err(p))


def test_error_header_only(tmp_path: Path) -> None:
    p = tmp_path / "rec.csv"
    p.write_text(HEADER + "\n")
    assert "no data rows" in str(_err(p))


def test_error_truncated_last_line(tmp_path: Path) -> None:
    rows = _rows()
    text = HEADER + "\n" + "\n".join(",".join(map(repr, r)) for r in rows)
    p = tmp_path / "rec.csv"
    p.write_text(text[: text.rfind(",") - 2])  # cut mid-row, no final newline
    e = _err(p)
    assert "truncated" in str(e) and e.row == len(rows) and e.line == len(rows) + 1


def test_error_row_with_wrong_field_count(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[10].append(0)
    e = _err(_write(tmp_path, rows))
    assert e.row == 11 and "8 fields, the header has 7" in str(e)


def test_error_blank_line_inside_the_data(tmp_path: Path) -> None:
    rows = _rows(n=20)
    lines = [",".join(map(repr, r)) for r in rows]
    lines.insert(7, "")
    p = tmp_path / "rec.csv"
    p.write_text(HEADER + "\n" + "\n".join(lines) + "\n")
    e = _err(p)
    assert "blank line" in str(e) and e.row == 8


def test_error_comment_character_is_not_a_comment(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows(n=20)]
    rows[4][3] = "#1"
    e = _err(_write(tmp_path, rows))
    assert (e.column, e.row) == ("emg3", 5)


def test_error_wrong_separator(tmp_path: Path) -> None:
    p = tmp_path / "rec.csv"
    p.write_text("t;emg1\n0;0,5\n0,001;0,7\n")
    assert "separated by semicolons" in str(_err(p))


def test_error_single_sample(tmp_path: Path) -> None:
    assert "only 1 sample" in str(_err(_write(tmp_path, _rows(n=1))))


# ---------------------------------------------------------------------------- warnings
def _rec(emg: np.ndarray, fs: float = 1000.0) -> Recording:
    return Recording(t=np.arange(emg.shape[0]) / fs, emg=emg, fs_hz=fs)


def test_warning_flat_channel() -> None:
    emg = np.random.default_rng(0).normal(size=(2000, 3))
    emg[500:1200, 1] = 0.25  # 0.7 s stuck
    w = validate_recording(_rec(emg), source="mem")
    assert any("'emg2' is flat" in x and "0.7 s from t=0.5 s" in x for x in w)
    emg[:, 2] = 0.0
    w = validate_recording(_rec(emg), source="mem")
    assert any("'emg3' is flat" in x and "whole recording" in x for x in w)


def test_warning_weak_channel() -> None:
    emg = np.random.default_rng(0).normal(size=(1000, 4))
    emg[:, 3] *= 1e-4
    w = validate_recording(_rec(emg), source="mem")
    assert any("'emg4'" in x and "as strong as the median" in x for x in w)


def test_warning_clipped_channel() -> None:
    emg = np.random.default_rng(0).normal(size=(4000, 2)) * 3
    emg[:, 0] = np.clip(emg[:, 0], -2.0, 2.0)  # about 50 % at the rails
    w = validate_recording(_rec(emg), source="mem")
    assert any("'emg1' looks clipped" in x and "maximum 2" in x for x in w)
    assert any("'emg1' looks clipped" in x and "minimum -2" in x for x in w)
    assert not any("'emg2'" in x for x in w)


def test_warning_stored_rate_disagrees_with_timestamps() -> None:
    emg = np.random.default_rng(0).normal(size=(100, 2))
    rec = Recording(t=np.arange(100) / 1000.0, emg=emg, fs_hz=1024.0)
    assert any("stored rate" in x for x in validate_recording(rec, source="mem"))


def test_force_limit_applies_only_to_newtons() -> None:
    n = 100
    rec = Recording(t=np.arange(n) / 100.0, emg=np.random.default_rng(0).normal(size=(n, 1)), fs_hz=100.0,
                    force=np.full(n, 3000.0), force_names=("fz",), units={"emg": "a.u.", "force": "counts"})
    validate_recording(rec, source="mem")  # counts: no limit
    with pytest.raises(RecordingError, match="500"):
        validate_recording(Recording(t=rec.t, emg=rec.emg, fs_hz=100.0, force=rec.force), source="mem")


def test_validation_config_checks_its_fields() -> None:
    with pytest.raises(ValueError, match="max_gap_factor"):
        ValidationConfig(max_gap_factor=1.0)
    with pytest.raises(ValueError, match="clip_fraction"):
        ValidationConfig(clip_fraction=0.0)

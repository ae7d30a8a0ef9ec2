"""Demonstrations: round trips (CSV with/without ids, NPZ, HDF5) and the shared validation rules."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from myocollab.data.demos import Demonstration, read_demos, write_demos
from myocollab.data.validate import RecordingError


def _demo(n: int = 300, fs: float = 100.0, seed: int = 0, demo_id: str = "") -> Demonstration:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    f = np.stack([5 * np.sin(t + k) for k in range(3)], 1) + rng.normal(size=(n, 3)) * 0.1
    v = np.clip(0.004 * f, -0.02, 0.02)
    meta = {"demo_id": demo_id} if demo_id else {}
    return Demonstration(t, f, v, {**meta, "operator": "sim", "seed": seed})


@pytest.mark.parametrize("ext", ["csv", "npz", "h5"])
def test_several_demos_round_trip(tmp_path: Path, ext: str) -> None:
    demos = [_demo(seed=0, demo_id="a"), _demo(n=150, seed=1, demo_id="b"), _demo(n=80, seed=2, demo_id="c")]
    back = read_demos(write_demos(demos, tmp_path / f"d.{ext}"))
    assert [d.demo_id for d in back] == ["a", "b", "c"]
    for d, b in zip(demos, back, strict=True):
        assert np.array_equal(d.t, b.t) and np.array_equal(d.force, b.force) and np.array_equal(d.velocity, b.velocity)
        assert b.fs_hz == 100.0 and b.meta["warnings"] == []
        if ext != "csv":
            assert b.meta["operator"] == "sim" and b.meta["seed"] == d.meta["seed"]


def test_single_demo_csv_has_the_plain_contract_header(tmp_path: Path) -> None:
    p = write_demos([_demo()], tmp_path / "d.csv")
    assert p.read_text().splitlines()[0] == "t,fx,fy,fz,vx,vy,vz"
    (back,) = read_demos(p)
    assert back.demo_id == "0" and back.n_samples == 300
    write_demos([back], p)  # reading and writing again keeps the plain header
    assert p.read_text().splitlines()[0] == "t,fx,fy,fz,vx,vy,vz"


def test_multi_demo_csv_uses_a_demo_column(tmp_path: Path) -> None:
    p = write_demos([_demo(), _demo(seed=1)], tmp_path / "d.csv")
    lines = p.read_text().splitlines()
    assert lines[0] == "demo,t,fx,fy,fz,vx,vy,vz" and lines[1].startswith("0,0.0,") and lines[-1].startswith("1,")


def test_demo_rows_must_be_contiguous(tmp_path: Path) -> None:
    p = write_demos([_demo(n=20, demo_id="a"), _demo(n=20, demo_id="b")], tmp_path / "d.csv")
    lines = p.read_text().splitlines()
    lines.append("a," + lines[-1].split(",", 1)[1])
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match="not contiguous") as e:
        read_demos(p)
    assert e.value.row == 41 and e.value.column == "demo"


def test_validation_rules_are_shared_and_locate_rows_in_the_file(tmp_path: Path) -> None:
    p = write_demos([_demo(n=20, demo_id="a"), _demo(n=20, demo_id="b")], tmp_path / "d.csv")
    lines = p.read_text().splitlines()
    cells = lines[25].split(",")  # demo b, its 5th sample: file row 25, line 26
    cells[5] = "nan"
    lines[25] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"demo b.*NaN") as e:
        read_demos(p)
    assert (e.value.column, e.value.row, e.value.line) == ("vx", 25, 26)


def test_gap_velocity_force_and_table_errors(tmp_path: Path) -> None:
    d = _demo(n=50)
    keep = np.r_[0:20, 25:50]
    with pytest.raises(RecordingError, match="gap"):
        write_demos([Demonstration(d.t[keep], d.force[keep], d.velocity[keep])], tmp_path / "g.csv")
    assert not (tmp_path / "g.csv").exists()
    with pytest.raises(RecordingError, match="velocity"):
        write_demos([Demonstration(d.t, d.force, d.velocity + 9.0)], tmp_path / "v.npz")
    with pytest.raises(RecordingError, match="force"):
        write_demos([Demonstration(d.t, d.force * 1000, d.velocity)], tmp_path / "f.h5")
    (tmp_path / "x.csv").write_text("t,fx,fy,fz,vx,vy\n0,1,2,3,4,5\n")
    with pytest.raises(RecordingError, match="missing column.*'vz'"):
        read_demos(tmp_path / "x.csv")
    (tmp_path / "y.csv").write_text("t,fx,fy,fz,vx,vy,vz,q\n0,1,2,3,4,5,6,7\n0.1,1,2,3,4,5,6,7\n")
    with pytest.raises(RecordingError, match="not part of the demonstration contract"):
        read_demos(tmp_path / "y.csv")


def test_shapes_and_ids_are_checked() -> None:
    with pytest.raises(ValueError, match="velocity"):
        Demonstration(np.arange(5.0), np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="unique"):
        write_demos([_demo(demo_id="a"), _demo(demo_id="a")], "unused.csv")

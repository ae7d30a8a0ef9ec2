"""ColumnMap: the --columns syntax, JSON form and the contract header rules."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from myocollab.config import ANGLE_NAMES, FORCE_NAMES
from myocollab.data.columns import ColumnMap

CONTRACT = "t,emg1,emg2,emg3,emg4,emg5,emg6,elbow,shoulder_x,shoulder_y,shoulder_z,fx,fy,fz"


def test_default_is_the_contract_header() -> None:
    assert ",".join(ColumnMap.default().columns) == CONTRACT
    assert ColumnMap.default(n_emg=2).emg == ("emg1", "emg2")


def test_parse_example_from_the_docs() -> None:
    cm = ColumnMap.parse("t=time,emg=ch1;ch2;ch3,angles=,force=Fz")
    assert cm.t == "time"
    assert cm.emg == ("ch1", "ch2", "ch3")
    assert cm.angles == ()
    assert cm.force == ("Fz",)
    assert cm.fs_hz is None


def test_parse_ranges_aliases_and_defaults() -> None:
    cm = ColumnMap.parse(" emg = ch1..ch4 ; aux ")
    assert cm.emg == ("ch1", "ch2", "ch3", "ch4", "aux")
    assert cm.t == "t"  # the only role with a default
    assert cm.angles == () and cm.force == ()
    assert ColumnMap.parse("emg=e1..3").emg == ("e1", "e2", "e3")
    cm2 = ColumnMap.parse("time=,fs=500,emg=a;b")
    assert cm2.t is None and cm2.fs_hz == 500.0


def test_spec_round_trip() -> None:
    cm = ColumnMap(t="time", emg=("a", "b"), angles=("elbow",), force=("fz",), fs_hz=250.0)
    assert ColumnMap.parse(cm.to_spec()) == cm
    assert ColumnMap.parse(ColumnMap.default().to_spec()) == ColumnMap.default()


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("t=time", "emg role is required"),
        ("emg=a,emg=b", "given twice"),
        ("emg=a,colour=red", "unknown role 'colour'"),
        ("emg=a,angles", "not of the form role=value"),
        ("emg=a,fs_hz=fast", "not a number"),
        ("t=,emg=a", "fs_hz must be given"),
        ("emg=a;a", "mapped twice"),
        ("emg=a,force=a", "mapped twice"),
        ("emg=ch5..ch2", "backwards"),
        ("emg=ch1..x3", "share the prefix"),
        ("emg=a,fs_hz=-1", "fs_hz must be > 0"),
    ],
)
def test_parse_errors_name_the_problem(spec: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ColumnMap.parse(spec)


def test_from_json(tmp_path: Path) -> None:
    p = tmp_path / "map.json"
    p.write_text(json.dumps({"t": None, "emg": ["x", "y"], "force": "F", "fs_hz": 100}))
    cm = ColumnMap.from_json(p)
    assert cm == ColumnMap(t=None, emg=("x", "y"), force=("F",), angles=(), fs_hz=100.0)
    assert ColumnMap.from_option(str(p)) == cm
    assert ColumnMap.from_dict(cm.to_dict()) == cm
    p.write_text(json.dumps({"emg": ["x"], "colour": 1}))
    with pytest.raises(ValueError, match="unknown key"):
        ColumnMap.from_json(p)
    p.write_text("{not json")
    with pytest.raises(ValueError, match="map.json"):
        ColumnMap.from_json(p)


def test_contract_header_any_channel_count_and_optional_blocks() -> None:
    cm = ColumnMap.from_contract_header(["t", "emg2", "emg1", "emg3", "fx", "fy", "fz"])
    assert cm.emg == ("emg1", "emg2", "emg3") and cm.angles == () and cm.force == FORCE_NAMES
    cm = ColumnMap.from_contract_header(["t", "emg1", *ANGLE_NAMES])
    assert cm.angles == ANGLE_NAMES and cm.force == ()
    assert ColumnMap.default().is_contract()
    assert not ColumnMap.for_names(["biceps"]).is_contract()


@pytest.mark.parametrize(
    ("header", "match"),
    [
        (["time", "emg1"], "missing column 't'"),
        (["t", "fx", "fy", "fz"], "no EMG columns"),
        (["t", "emg1", "emg3"], "missing EMG column.*emg2"),
        (["t", "emg1", "elbow"], "missing angle column.*shoulder_x"),
        (["t", "emg1", "fz"], "missing force column.*fx"),
    ],
)
def test_contract_header_errors(header: list[str], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ColumnMap.from_contract_header(header)

"""myocollab.atomic: the one atomic-write helper (temp file beside the target, then os.replace)."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from myocollab.atomic import atomic_path, write_bytes_atomic, write_json_atomic, write_text_atomic


class _Boom(RuntimeError):
    pass


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def _expected_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def test_write_text_creates_parents_and_returns_path(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "notes.md"
    out = write_text_atomic(target, "R² ± 1\nline 2\r\n")
    assert out == target
    assert target.read_bytes() == "R² ± 1\nline 2\r\n".encode()  # UTF-8, newlines as given
    assert sorted(p.name for p in target.parent.iterdir()) == ["notes.md"]


def test_write_text_other_encoding(tmp_path: Path) -> None:
    target = write_text_atomic(tmp_path / "x.txt", "é", encoding="latin-1")
    assert target.read_bytes() == b"\xe9"


def test_write_bytes_overwrites(tmp_path: Path) -> None:
    target = tmp_path / "blob.bin"
    target.write_bytes(b"old")
    assert write_bytes_atomic(target, b"\x00\x01new") == target
    assert target.read_bytes() == b"\x00\x01new"
    assert list(tmp_path.iterdir()) == [target]


def test_write_json_defaults_indent_sorted_str_fallback(tmp_path: Path) -> None:
    target = tmp_path / "d.json"
    write_json_atomic(target, {"b": 1, "a": Path("p/q"), "n": math.nan})
    text = target.read_text()
    assert text == '{\n  "a": "p/q",\n  "b": 1,\n  "n": NaN\n}'  # indent 2, sorted, default=str, NaN allowed
    assert json.loads(text)["a"] == "p/q"


def test_write_json_kwargs_override_defaults(tmp_path: Path) -> None:
    target = tmp_path / "d.json"
    write_json_atomic(target, {"b": 1, "a": 2}, sort_keys=False, indent=None)
    assert target.read_text() == '{"b": 1, "a": 2}'
    with pytest.raises(ValueError):
        write_json_atomic(target, {"x": math.inf}, allow_nan=False)
    assert target.read_text() == '{"b": 1, "a": 2}'  # failed write left the old file


def test_write_json_unencodable_with_default_none_raises_and_writes_nothing(tmp_path: Path) -> None:
    target = tmp_path / "d.json"
    with pytest.raises(TypeError):
        write_json_atomic(target, {"x": object()}, default=None)
    assert list(tmp_path.iterdir()) == []


def test_exception_inside_leaves_old_file_and_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "keep.txt"
    target.write_text("old content")
    with pytest.raises(_Boom), atomic_path(target) as tmp:
        tmp.write_text("half-writ")
        assert tmp.exists() and tmp != target
        raise _Boom
    assert target.read_text() == "old content"
    assert list(tmp_path.iterdir()) == [target]


def test_exception_inside_without_old_file_creates_nothing(tmp_path: Path) -> None:
    with pytest.raises(_Boom), atomic_path(tmp_path / "new.npz") as tmp:
        np.savez(tmp, a=np.arange(3))
        raise _Boom
    assert list(tmp_path.iterdir()) == []


def test_temp_is_beside_target_hidden_and_keeps_suffix(tmp_path: Path) -> None:
    target = tmp_path / "arrays.npz"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent
        assert tmp.name.startswith(".arrays.npz.")
        assert tmp.suffix == ".npz"
        assert tmp.name.endswith(".tmp.npz")
        np.savez(tmp, a=np.arange(4))  # np.savez would append ".npz" if the suffix were lost
    with np.load(target) as z:
        np.testing.assert_array_equal(z["a"], np.arange(4))
    assert list(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_permissions_follow_umask_not_0600(tmp_path: Path, umask: int) -> None:
    old = os.umask(umask)
    try:
        p1 = write_text_atomic(tmp_path / "t.txt", "x")
        p2 = write_json_atomic(tmp_path / "j.json", {})
        with atomic_path(tmp_path / "c.bin") as tmp:
            tmp.write_bytes(b"1")
        for p in (p1, p2, tmp_path / "c.bin"):
            assert _mode(p) == 0o666 & ~umask == _expected_mode()
        if umask != 0o077:
            assert _mode(p1) != 0o600
    finally:
        os.umask(old)


def test_data_atomic_reexport_is_the_same_object() -> None:
    from myocollab.data import _atomic

    assert _atomic.atomic_path is atomic_path
    assert _atomic.write_json_atomic is write_json_atomic


def test_sweep_write_json_atomic_is_the_shared_one() -> None:
    # the demo's old stage runner (experiments/stages.py) became the sweep engine's cells, runner and cache
    from myocollab.sweep import cache, runner

    assert runner.write_json_atomic is write_json_atomic and cache.write_json_atomic is write_json_atomic

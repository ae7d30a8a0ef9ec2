"""Cell cache: whole-folder commits, exclusive locks, and two processes sharing one cache."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

from myocollab.sweep.cache import CellCache
from myocollab.sweep.cells import Cell, CellOutput


def _cell(key: str) -> Cell:
    return Cell(id=f"test/{key}", kind="recordings", config={"k": key}, key=key)


def test_commit_round_trips_and_never_overwrites(tmp_path: Path) -> None:
    cache = CellCache(tmp_path)
    out = CellOutput({"x": 1.5}, {"cell_seconds": 2.0}, {"a.bin": b"\x00\x01", "sub/b.txt": b"hello"})
    assert not cache.has("k1")
    assert cache.commit(_cell("k1"), out, {"up": "k0"})
    assert cache.has("k1")
    entry = cache.entry("k1")
    assert entry["result"] == {"x": 1.5} and entry["upstream"] == {"up": "k0"} and entry["id"] == "test/k1"
    back = cache.load_output("k1")
    assert back.files == out.files and back.result == out.result
    # a second commit of the same key (another sweep finished it too) is dropped, the first stays
    assert not cache.commit(_cell("k1"), CellOutput({"x": 99.0}), {})
    assert cache.entry("k1")["result"] == {"x": 1.5}
    assert list(cache.staging.iterdir()) == []


def test_failed_commit_leaves_nothing(tmp_path: Path) -> None:
    cache = CellCache(tmp_path)
    bad = CellOutput({"x": object()})  # not JSON: refused before the rename
    try:
        cache.commit(_cell("k2"), bad, {})
    except TypeError:
        pass
    assert not cache.has("k2") and not cache.dir("k2").exists()
    assert list(cache.staging.iterdir()) == []


def test_lock_is_exclusive_and_released(tmp_path: Path) -> None:
    cache = CellCache(tmp_path)
    first = cache.try_lock("k")
    assert first is not None
    assert cache.try_lock("k") is None  # a second holder (here: another open file) is refused
    assert cache.try_lock("other") is not None
    first.release()
    again = cache.try_lock("k")
    assert again is not None
    again.release()


_WORKER = textwrap.dedent("""
    import json, sys, time
    from myocollab.sweep.cache import CellCache
    from myocollab.sweep.cells import Cell, CellOutput

    root, name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    cache = CellCache(root)
    ran = []
    deadline = time.monotonic() + 60.0
    pending = [f"key{i:03d}" for i in range(n)]
    while pending and time.monotonic() < deadline:
        for key in list(pending):
            if cache.has(key):
                pending.remove(key)
                continue
            lock = cache.try_lock(key)
            if lock is None:
                continue  # the other process runs it
            try:
                if not cache.has(key):
                    time.sleep(0.002)  # 'work' while holding the lock
                    blob = (name + key).encode() * 20000
                    assert cache.commit(Cell(key, "recordings", {"k": key}, key=key),
                                        CellOutput({"by": name, "key": key}, {}, {"data.bin": blob}), {})
                    ran.append(key)
            finally:
                lock.release()
            pending.remove(key)
        time.sleep(0.001)
    print(json.dumps({"ran": ran, "left": pending}))
""")


def test_two_processes_sharing_a_cache_run_each_cell_once(tmp_path: Path) -> None:
    n = 60
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(tmp_path), name, str(n)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for name in ("A", "B")]
    outs = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr[-2000:]
        outs.append(json.loads(stdout.strip().splitlines()[-1]))
    ran_a, ran_b = set(outs[0]["ran"]), set(outs[1]["ran"])
    assert not outs[0]["left"] and not outs[1]["left"]
    assert ran_a.isdisjoint(ran_b)  # nothing duplicated
    assert ran_a | ran_b == {f"key{i:03d}" for i in range(n)}  # nothing lost
    cache = CellCache(tmp_path)
    for i in range(n):  # every committed folder is whole and from the process that ran it
        key = f"key{i:03d}"
        entry = cache.entry(key)
        by = entry["result"]["by"]
        assert key in (ran_a if by == "A" else ran_b)
        assert (cache.dir(key) / "files" / "data.bin").read_bytes() == (by + key).encode() * 20000
    assert list(cache.staging.iterdir()) == []

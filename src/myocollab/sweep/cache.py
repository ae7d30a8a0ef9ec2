"""The cell cache: one folder per finished cell, named by its key, committed by an atomic rename.

Layout under the cache root::

    cells/<key>/cell.json     the cell's id, kind, config, upstream keys, result and timing
    cells/<key>/files/...     its files (recordings, the trained model, checkpoints)
    staging/                  outputs being written (``<key>.<random>/``), renamed into cells/
    locks/<key>.lock          held (``flock``) by the sweep that is running the cell

A cell folder appears whole or not at all: it is written under ``staging/`` and renamed into
``cells/`` in one ``os.rename``; when another sweep committed the same key first, the rename
fails and the copy is dropped (same key, same result). Before running a cell a sweep takes
its lock without waiting; a second sweep sharing the cache finds it held, waits for the
folder to appear, and takes over if the first sweep dies (the kernel drops a dead process's
``flock``). So two sweeps sharing a cache never run a cell twice at the same time, never see a
half-written cell and never overwrite one.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Any

from myocollab.atomic import write_json_atomic
from myocollab.sweep.cells import CELL_VERSION, Cell, CellOutput

__all__ = ["CellCache", "CellLock"]


class CellLock:
    """An exclusive, non-blocking ``flock`` on ``locks/<key>.lock``; :meth:`release` frees it."""

    def __init__(self, fh: IO[str]) -> None:
        self._fh: IO[str] | None = fh

    def release(self) -> None:
        if self._fh is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


class CellCache:
    """Finished cells under ``root`` (see the module docstring)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.cells = self.root / "cells"
        self.staging = self.root / "staging"
        self.locks = self.root / "locks"
        for d in (self.cells, self.staging, self.locks):
            d.mkdir(parents=True, exist_ok=True)

    def dir(self, key: str) -> Path:
        """The folder of the cell ``key`` (exists once committed)."""
        return self.cells / key

    def has(self, key: str) -> bool:
        """True when the cell ``key`` is committed."""
        return (self.cells / key / "cell.json").is_file()

    def entry(self, key: str) -> dict[str, Any]:
        """The committed ``cell.json`` of ``key``."""
        return dict(json.loads((self.cells / key / "cell.json").read_text()))

    def load_output(self, key: str) -> CellOutput:
        """The committed output of ``key`` with its files in memory."""
        entry = self.entry(key)
        root = self.cells / key / "files"
        files = {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
        return CellOutput(entry["result"], entry.get("timing", {}), files)

    def try_lock(self, key: str) -> CellLock | None:
        """Take the cell's lock without waiting; None when another process holds it."""
        fh = open(self.locks / f"{key}.lock", "a+", encoding="utf-8")  # noqa: SIM115 - held until release
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            return None
        return CellLock(fh)

    def commit(self, cell: Cell, output: CellOutput, upstream_keys: dict[str, str]) -> bool:
        """Write ``output`` as the cell ``cell.key``; False when it was already committed (ours dropped)."""
        if self.has(cell.key):
            return False
        stage = Path(tempfile.mkdtemp(prefix=f"{cell.key}.", dir=self.staging))
        try:
            for rel, data in output.files.items():
                target = stage / "files" / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            (stage / "files").mkdir(exist_ok=True)
            write_json_atomic(stage / "cell.json", {
                "version": CELL_VERSION, "key": cell.key, "id": cell.id, "kind": cell.kind, "config": cell.config,
                "upstream": upstream_keys, "result": output.result, "timing": output.timing,
            }, default=None)
            os.chmod(stage, 0o755)
            try:
                os.rename(stage, self.cells / cell.key)
            except OSError:  # committed meanwhile by another sweep (ENOTEMPTY / EEXIST)
                if self.has(cell.key):
                    return False
                raise
            return True
        finally:
            if stage.exists():
                shutil.rmtree(stage, ignore_errors=True)

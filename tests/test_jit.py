"""myocollab.jit: composed kernels and their on-disk cache."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from myocollab.jit import BufferViews

SRC = Path(__file__).resolve().parents[1] / "src"


def _run(path: Path) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), str(SRC)])}
    code = "import kb, ka; print(kb.g(1.0), ka.f(1.0))"
    return subprocess.run([sys.executable, "-c", code], cwd=path, env=env, capture_output=True, text=True,
                          check=True, timeout=120).stdout.strip()


def test_a_composed_kernel_is_recompiled_when_a_callee_in_another_file_changes(tmp_path: Path) -> None:
    """numba invalidates a cached function only when its own file changes; a kernel composed of
    kernels from other files (the streaming force estimator's chunk kernel) must not load stale
    machine code after one of them is edited."""
    (tmp_path / "ka.py").write_text("from myocollab.jit import kernel\n\n\n@kernel\ndef f(x):\n    return x + 1.0\n")
    (tmp_path / "kb.py").write_text(
        "from ka import f\n\nfrom myocollab.jit import kernel\n\n\n@kernel\ndef g(x):\n    return f(x) * 2.0\n"
    )
    assert _run(tmp_path) == "4.0 2.0"
    time.sleep(0.01)
    (tmp_path / "ka.py").write_text("from myocollab.jit import kernel\n\n\n@kernel\ndef f(x):\n    return x + 10.0\n")
    assert _run(tmp_path) == "22.0 11.0"


class _Views(BufferViews):
    def __init__(self) -> None:
        self._buf = np.zeros(4)
        self._bind_views()

    def _bind_views(self) -> None:
        self._head, self._tail = self._buf[:2], self._buf[2:]


@pytest.mark.parametrize("copy_fn", [copy.deepcopy, lambda o: pickle.loads(pickle.dumps(o))], ids=["deepcopy", "pickle"])
def test_buffer_views_are_rebound_to_the_copys_buffer(copy_fn: Any) -> None:
    a = _Views()
    a._buf[:] = [1.0, 2.0, 3.0, 4.0]
    b = copy_fn(a)
    b._buf[0] = 10.0  # written through the buffer (as a kernel does), read through the view
    assert b._head[0] == 10.0 and np.shares_memory(b._head, b._buf) and np.shares_memory(b._tail, b._buf)
    assert a._head[0] == 1.0 and not np.shares_memory(a._buf, b._buf)


"""myocollab.jit: composed kernels and their on-disk cache."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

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

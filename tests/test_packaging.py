"""Ecosystem conventions: Gymnasium registration on import, and a plain ``pip install .``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_import_myocollab_registers_the_env() -> None:
    """``import myocollab, gymnasium; gymnasium.make(...)`` works in a fresh interpreter."""
    code = (
        "import sys, myocollab, gymnasium\n"
        "assert 'myocollab.sim' not in sys.modules, 'registration must not load the simulator'\n"
        "env = gymnasium.make('myocollab/CollabAssembly-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["CollabAssemblyEnv", "(6,)"]


def test_pyproject_torch_is_a_range_and_constraints_pin_it() -> None:
    """The package declares a range; the exact build lives in constraints.txt and satisfies it."""
    import tomllib

    from packaging.requirements import Requirement

    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    torch_req = Requirement(next(d for d in deps if d.startswith("torch")))
    assert not any(s.operator == "==" for s in torch_req.specifier), torch_req
    pins = [
        Requirement(line)
        for line in (REPO / "constraints.txt").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    pin = next(p for p in pins if p.name == "torch")
    (exact,) = [s.version for s in pin.specifier if s.operator == "=="]
    assert torch_req.specifier.contains(exact)


@pytest.mark.slow
def test_pip_install_into_a_fresh_venv_then_help(tmp_path: Path) -> None:
    """``pip install .`` (no Makefile) into a new venv, then ``myocollab --help``.

    Nothing is downloaded (``--no-index``): the dependencies are this environment's, seen
    through a ``.pth`` line (which does not activate the editable install of the checkout), and
    the resolver must find them all acceptable, torch 2.13.0 included (``-c constraints.txt``).
    """
    src = tmp_path / "src_copy"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "constraints.txt"):
        shutil.copy2(REPO / name, src / name)
    shutil.copytree(
        REPO / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    )
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    purelib = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True, timeout=60,
    ).stdout.strip()
    Path(purelib, "_myocollab_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-index", "--no-build-isolation",
         "-c", str(src / "constraints.txt"), str(src)],
        capture_output=True, text=True, timeout=600, env=env, check=False,
    )
    assert install.returncode == 0, install.stdout[-3000:] + install.stderr[-3000:]
    helped = subprocess.run([str(venv / "bin" / "myocollab"), "--help"], capture_output=True, text=True,
                            timeout=120, env=env, check=False)
    assert helped.returncode == 0, helped.stderr
    for group in ("data", "force", "control", "runtime", "demo"):
        assert group in helped.stdout
    probe = subprocess.run(
        [str(py), "-c",
         "import json, importlib.metadata as md, myocollab, torch; "
         "print(json.dumps({'file': myocollab.__file__, 'torch': torch.__version__, "
         "'requires': md.requires('myocollab')}))"],
        capture_output=True, text=True, timeout=120, env=env, check=False,
    )
    assert probe.returncode == 0, probe.stderr
    info = json.loads(probe.stdout)
    assert info["file"].startswith(purelib), info["file"]  # the installed copy, not the checkout
    assert info["torch"].split("+")[0] == "2.13.0"
    assert any(r.replace(" ", "").startswith("torch") and "==" not in r for r in info["requires"])

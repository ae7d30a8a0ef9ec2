"""Running sweeps: determinism across worker counts, lost workers, failures, resume, the CLI.

The default tests use a tiny sweep (one participant, an 8-s calibration session, FOS and a
one-epoch LSTM: three cells of seconds each; the statistics over participants are tested on
hand-made results in test_sweep_aggregate.py). The Ray executor, two whole sweeps sharing a cache, an
interrupted driver and the shipped example run under ``-m slow``.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from myocollab.sweep.cache import CellCache
from myocollab.sweep.cells import FAULTS_ENV
from myocollab.sweep.config import parse_sweep_config
from myocollab.sweep.executors import LocalExecutor
from myocollab.sweep.runner import SweepResult, run_sweep

REPO = Path(__file__).resolve().parents[2]

TINY_TOML = """
[sweep]
name = "tiny"
seeds = [0]

[[participants]]
seeds = [1]

[sessions]
calibration_s = 8.0
test_s = 4.0

[force]
models = ["fos", "lstm"]
epochs = 1

[force.hyperparameters.lstm]
hidden_size = 4
window_s = 1.0
stride_s = 0.5
"""


def _tiny() -> Any:
    import tomllib

    return parse_sweep_config(tomllib.loads(TINY_TOML), "tiny.toml")


def _run(out: Path, workers: int, env: dict[str, str] | None = None, cache: Path | None = None) -> SweepResult:
    return run_sweep(_tiny(), out, LocalExecutor(workers, env=env), cache_dir=cache, figure=False)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    """The tiny sweep on one worker, from an empty cache."""
    res = _run(tmp_path_factory.mktemp("ref"), 1)
    assert res.ok, res.failed
    return res


def test_reference_sweep_writes_tables_and_reruns_from_cache(reference: SweepResult) -> None:
    s = reference.summary
    assert s["complete"] and s["failed"] == [] and s["n_cells"] == 3
    rows = {(r["model"], r["axis"]): r for r in s["table3"]}
    assert set(rows) == {(m, a) for m in ("fos", "lstm") for a in ("x", "y", "z")}
    assert all(r["n_participants"] == 1 for r in rows.values())
    per = [r for r in s["table3_per_participant"] if r["model"] == "fos" and r["axis"] == "x"]
    assert [r["participant"] for r in per] == ["p1"]
    fos = CellCache(reference.cache_dir).entry(reference.state.cells["force/p1/fos"].cell.key)["result"]
    assert rows[("fos", "x")]["mean_error"]["mean"] == fos["metrics"]["x"]["mean_error"]
    assert (reference.out_dir / "table3.md").read_text().count("| FOS |") == 3 + 3
    before = (reference.out_dir / "summary.json").read_bytes()
    again = _run(reference.out_dir, 1)
    assert {c.status for c in again.state.cells.values()} == {"cached"}
    assert (reference.out_dir / "summary.json").read_bytes() == before


def test_two_workers_and_a_lost_worker_give_the_bit_identical_summary(
    reference: SweepResult, tmp_path: Path
) -> None:
    faults = tmp_path / "faults"
    faults.mkdir()
    (faults / "force__p1__lstm__s0.exit").write_text("")  # that cell's worker dies once, mid-cell
    res = _run(tmp_path / "out", 2, env={FAULTS_ENV: str(faults)})
    assert res.ok, res.failed
    assert not (faults / "force__p1__lstm__s0.exit").exists()  # the fault fired
    retries = json.loads((res.out_dir / "run.json").read_text())["retries"]
    assert retries.get("force/p1/lstm/s0") == 1
    cache = CellCache(res.cache_dir)
    assert len(list(cache.cells.iterdir())) == 3 and list(cache.staging.iterdir()) == []  # none lost or doubled
    assert (res.out_dir / "summary.json").read_bytes() == (reference.out_dir / "summary.json").read_bytes()


def test_failed_cell_is_reported_then_resumed_alone(reference: SweepResult, tmp_path: Path) -> None:
    # An interrupted sweep: the reference cache without one finished cell.
    cache_dir = tmp_path / "cache"
    shutil.copytree(reference.cache_dir, cache_dir)
    lost_key = reference.state.cells["force/p1/fos"].cell.key
    shutil.rmtree(cache_dir / "cells" / lost_key)
    faults = tmp_path / "faults"
    faults.mkdir()
    (faults / "force__p1__fos.raise").write_text("")
    failed = _run(tmp_path / "out", 1, env={FAULTS_ENV: str(faults)}, cache=cache_dir)
    assert set(failed.failed) == {"force/p1/fos"}
    assert "injected fault" in failed.failed["force/p1/fos"]
    assert failed.summary["failed"] == ["force/p1/fos"] and not failed.summary["complete"]
    cells = json.loads((tmp_path / "out" / "cells.json").read_text())
    assert cells["force/p1/fos"]["status"] == "failed" and cells["force/p1/fos"]["cache"] is None
    resumed = _run(tmp_path / "out", 1, cache=cache_dir)
    statuses = {cid: c.status for cid, c in resumed.state.cells.items()}
    assert [cid for cid, s in statuses.items() if s == "done"] == ["force/p1/fos"]
    assert all(s == "cached" for cid, s in statuses.items() if cid != "force/p1/fos")
    assert (tmp_path / "out" / "summary.json").read_bytes() == (reference.out_dir / "summary.json").read_bytes()


def test_cli_refuses_bad_config_and_unknown_executor(tmp_path: Path) -> None:
    from myocollab.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text(TINY_TOML.replace('models = ["fos", "lstm"]', 'models = ["fos", "lstmm"]'))
    res = CliRunner().invoke(app, ["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "force.models[1]" in res.output and "lstmm" in res.output
    good = tmp_path / "good.toml"
    good.write_text(TINY_TOML)
    res = CliRunner().invoke(app, ["sweep", str(good), "--out", str(tmp_path / "o"), "--executor", "slurm"])
    assert res.exit_code == 2 and "choose from" in res.output
    assert not (tmp_path / "o").exists()  # nothing started, nothing written


# ---------------------------------------------------------------------------- slow
def _cli(args: list[str], env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    import os

    return subprocess.run([sys.executable, "-m", "myocollab", "sweep", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


@pytest.mark.slow
def test_cli_failed_cell_exits_nonzero_and_lists_it(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    faults = tmp_path / "faults"
    faults.mkdir()
    (faults / "rec__p1.raise").write_text("")
    res = _cli([str(cfg), "--out", str(tmp_path / "o"), "--workers", "2"], env={FAULTS_ENV: str(faults)})
    assert res.returncode == 1
    assert "rec/p1" in res.stderr and "injected fault" in res.stderr
    assert "force/p1/fos" in res.stderr and "upstream cell rec/p1 failed" in res.stderr  # blocked below it
    ok = _cli([str(cfg), "--out", str(tmp_path / "o"), "--workers", "2"])
    assert ok.returncode == 0, ok.stderr
    assert "3 run, 0 from the cache" in ok.stdout


@pytest.mark.slow
def test_ray_executor_matches_local_and_retries_a_lost_worker(reference: SweepResult, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from myocollab.sweep.executors import RayExecutor

    faults = tmp_path / "faults"
    faults.mkdir()
    (faults / "force__p1__fos.exit").write_text("")
    res = run_sweep(_tiny(), tmp_path / "out", RayExecutor(2, env={FAULTS_ENV: str(faults)}), figure=False)
    assert res.ok, res.failed
    assert not (faults / "force__p1__fos.exit").exists()  # the worker died once and Ray re-ran the task
    assert json.loads((res.out_dir / "run.json").read_text())["node_ips"] == ["127.0.0.1"]  # loopback only
    assert len(list(CellCache(res.cache_dir).cells.iterdir())) == 3
    assert (res.out_dir / "summary.json").read_bytes() == (reference.out_dir / "summary.json").read_bytes()


@pytest.mark.slow
def test_two_whole_sweeps_sharing_a_cache(reference: SweepResult, tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    cache = tmp_path / "cache"
    import os

    procs = [subprocess.Popen([sys.executable, "-m", "myocollab", "sweep", str(cfg), "--out", str(tmp_path / f"o{i}"),
                               "--workers", "1", "--cache-dir", str(cache)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=dict(os.environ)) for i in (1, 2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
    ran = [json.loads((tmp_path / f"o{i}" / "run.json").read_text())["counts"].get("done", 0) for i in (1, 2)]
    assert sum(ran) == 3  # each cell ran in exactly one of the two sweeps
    for i in (1, 2):
        got = json.loads((tmp_path / f"o{i}" / "summary.json").read_text())
        want = json.loads((reference.out_dir / "summary.json").read_text())
        assert got.pop("files") == [*want.pop("files"), "figure_participants.png"]  # the CLI draws the figure
        assert got == want
    assert len(list(CellCache(cache).cells.iterdir())) == 3 and list(CellCache(cache).staging.iterdir()) == []


@pytest.mark.slow
def test_interrupted_driver_resumes_with_the_unfinished_cells(reference: SweepResult, tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    cache = CellCache(tmp_path / "o" / "cache")
    proc = subprocess.Popen([sys.executable, "-m", "myocollab", "sweep", str(cfg), "--out", str(tmp_path / "o"),
                             "--workers", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(cache.cells.iterdir())) < 1:
        time.sleep(0.2)
    import os

    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, mid-sweep
    proc.wait(timeout=30)
    finished = len(list(cache.cells.iterdir()))
    assert 1 <= finished < 3
    res = _run(tmp_path / "o", 1)
    assert res.state.count("done") == 3 - finished and res.state.count("cached") == finished
    assert (tmp_path / "o" / "summary.json").read_bytes() == (reference.out_dir / "summary.json").read_bytes()


@pytest.mark.slow
def test_example_sweep_small(tmp_path: Path) -> None:
    res = _cli([str(REPO / "configs" / "sweep_small.toml"), "--out", str(tmp_path / "small")], timeout=1200)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((tmp_path / "small" / "summary.json").read_text())
    assert summary["complete"] and {r["model"] for r in summary["table3"]} == {"fos", "lstm"}
    assert all(r["n_participants"] == 2 for r in summary["table3"])
    assert (tmp_path / "small" / "figure_participants.png").stat().st_size > 0


CTRL_TOML = TINY_TOML.split("[force.hyperparameters.lstm]")[0].replace('models = ["fos", "lstm"]', 'models = ["fos"]') + """
[control]
controllers = ["ADC"]
force_paths = ["true", "estimated"]
force_model = "fos"
budget = "smoke"
trials = 1
"""


@pytest.mark.slow
def test_controller_cells_on_both_force_paths(tmp_path: Path) -> None:
    import tomllib

    spec = parse_sweep_config(tomllib.loads(CTRL_TOML), "ctrl.toml")
    res = run_sweep(spec, tmp_path / "out", LocalExecutor(2), figure=True)
    assert res.ok, res.failed
    rows = {(r["participant"], r["force_path"]): r for r in res.summary["table5"]}
    assert set(rows) == {("p1", "true"), ("all (1)", "true"), ("p1", "estimated"), ("all (1)", "estimated")}
    assert rows[("p1", "true")]["summary"]["n_trials"] == 1
    cache = CellCache(res.cache_dir)
    est = cache.entry(res.state.cells["ctrl/p1/ADC/estimated/s0"].cell.key)
    assert est["upstream"] == {"force_model": res.state.cells["force/p1/fos"].cell.key}
    assert est["result"]["force_path_label"].startswith("estimated")
    assert "| p1 | ADC | estimated |" in (tmp_path / "out" / "table5.md").read_text()

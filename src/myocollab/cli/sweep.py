"""CLI command: `myocollab sweep CONFIG.toml --out DIR` — many participants and seeds, in parallel."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from myocollab.cli._common import cell_progress, console, err_console, fail


def sweep(
    config: Path = typer.Argument(..., help="Sweep config (TOML; see docs/sweeps.md)."),
    out: Path = typer.Option(..., "--out", help="Output folder: summary.json, tables, figure, cells.json, run.json."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray."),
    workers: int | None = typer.Option(
        None, "--workers", help="Local processes, or the CPUs of a local Ray instance (default: cores available)."
    ),
    ray_address: str | None = typer.Option(
        None, "--ray-address", help="Existing Ray cluster: auto or HOST:PORT (default: start a local instance)."
    ),
    cache_dir: Path | None = typer.Option(
        None, "--cache-dir", help="Cell cache (default DIR/cache); sweeps may share one."
    ),
) -> None:
    """Run (or resume) a sweep: every participant x seed x force model / controller x force path as a cell.

    Finished cells are cached by a hash of their configuration and inputs; a re-run skips them,
    so an interrupted or partly failed sweep resumes. Exit 0 when every cell finished, 1 when any
    failed (they are listed and left for a re-run), 2 for a bad config or executor option.
    """
    from rich.markup import escape

    from myocollab.sweep.config import SweepConfigError, load_sweep_config
    from myocollab.sweep.executors import ExecutorError, make_executor
    from myocollab.sweep.runner import run_sweep

    try:
        spec = load_sweep_config(config)
    except SweepConfigError as exc:
        fail(escape(str(exc)))
    try:
        engine = make_executor(executor, workers, ray_address)
    except ExecutorError as exc:
        fail(escape(str(exc)))

    progress, on_update = cell_progress(f"sweep {spec.name}")

    t0 = time.perf_counter()
    try:
        with progress:
            result = run_sweep(spec, out, engine, cache_dir=cache_dir, on_update=on_update)
    except ExecutorError as exc:
        fail(escape(str(exc)))
    state = result.state
    console.print(f"{len(state.cells)} cells: {state.count('done')} run, {state.count('cached')} from the cache, "
                  f"{state.count('failed')} failed, {state.count('blocked')} blocked, in {time.perf_counter() - t0:.1f} s")
    slowest = state.slowest_done(3)
    if slowest:
        console.print("slowest cells: " + ", ".join(f"{escape(cid)} {s:.1f} s" for cid, s in slowest))
    table3 = result.summary.get("table3")
    if table3:
        means: dict[str, list[float]] = {}
        for row in table3:
            if row["mean_error"]["mean"] is not None:
                means.setdefault(row["display_name"], []).append(float(row["mean_error"]["mean"]))
        console.print("mean abs. error across participants (N, mean of axes): "
                      + ", ".join(f"{k} {sum(v) / len(v):.3f}" for k, v in means.items()))
    console.print(f"summary: {out / 'summary.json'}; tables: {', '.join(result.summary.get('files', []))}")
    if result.failed:
        err_console.print(f"[bold red]{len(result.failed)} cell(s) did not finish[/] (re-run the same command to "
                          "retry them; finished cells are kept):")
        for cid, err in result.failed.items():
            err_console.print(f"  [red]-[/] {escape(cid)}: {escape(err)}", highlight=False)
        raise typer.Exit(1)

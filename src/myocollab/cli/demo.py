"""CLI command: `myocollab demo` — the whole method in one run, on the sweep engine."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from myocollab.cli._common import (
    ARM_NAMES_HELP,
    RIG_HELP,
    cell_progress,
    console,
    err_console,
    fail,
    load_rig,
    seed_everything,
)


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Output folder (report.html is written here)."),
    quick: bool = typer.Option(False, "--quick", help="CI-sized protocol (about 2 minutes on 2 cores)."),
    force: bool = typer.Option(False, "--force", help="Drop the cached cells and redo every one."),
    seed: int = typer.Option(0, "--seed", help="Master seed."),
    arm: str = typer.Option("light", "--arm", help=f"Participant arm backend: {ARM_NAMES_HELP}."),
    trials: int | None = typer.Option(None, "--trials", help="Assembly trials per controller and force path "
                                      "(default 30; quick 4)."),
    calibration_s: float | None = typer.Option(
        None, "--calibration-s", help="Workstation calibration session per participant, s (default 300; quick 60; "
                                      "issue 12's calibration protocol uses 600, slower)."),
    force_path: str = typer.Option(
        "both", "--force-path",
        help="Force paths of the controller tables: 'both' (estimated first, then true), 'estimated' (each "
             "participant's calibrated AGA-TGNN in the loop) or 'true' (operator force + sensor noise).",
    ),
    controllers: str | None = typer.Option(
        None, "--controllers",
        help="Table 4 rows on both force paths, comma-separated, or 'all' (every registry row, the deviations "
             "too). Default: the paper's rows plus the paper-literal learner (GPRIL,ADC,proposed,proposed-literal,"
             "ablation) on both paths; quick: GPRIL,ADC,proposed,ablation on the true force, ADC,proposed on the "
             "estimated force.",
    ),
    rig: Path | None = typer.Option(
        None, "--rig", help=RIG_HELP + " Its timing and limits apply to every cell; its participant part is "
                                       "replaced by each simulated participant (seed k, --arm)."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray."),
    workers: int | None = typer.Option(
        None, "--workers", help="Local processes, or the CPUs of a local Ray instance (default: cores available). "
                                "The results do not depend on it."),
    ray_address: str | None = typer.Option(
        None, "--ray-address", help="Existing Ray cluster: auto or HOST:PORT (default: start a local instance)."),
) -> None:
    """Run the whole method on simulated participants and write DIR/report.html.

    Recordings and calibration coverage -> force models (Tables 2-3) -> demonstrations and skill
    criteria -> controllers trained and compared on the estimated force and on the true force
    (Tables 4-5) -> report. Every step is a cell of the sweep engine, run in parallel on
    --workers processes and cached in DIR/cache: a re-run reuses finished cells, an interrupted
    run resumes. DIR/summary.json is the same for any worker count; DIR/run.json has the times.
    """
    from dataclasses import replace

    from rich.markup import escape

    from myocollab.experiments.demo import ALL_ROWS, FORCE_PATHS, DemoConfig, cell_counts, run_demo
    from myocollab.sweep.executors import ExecutorError, make_executor

    seed_everything(seed)
    paths = {"both": FORCE_PATHS, "estimated": ("estimated",), "true": ("true",)}.get(force_path)
    if paths is None:
        fail(f"--force-path must be both, estimated or true, got {force_path!r}")
    try:
        cfg = DemoConfig.quick_config(seed=seed, arm=arm) if quick else DemoConfig(seed=seed, arm=arm)
        changes: dict[str, object] = {"force_paths": paths}
        if trials is not None:
            changes["trials"] = trials
        if calibration_s is not None:
            changes["train_s"] = calibration_s
        if rig is not None:
            changes["rig"] = load_rig(rig).to_dict()
        if controllers is not None:
            rows = ALL_ROWS if controllers.strip() == "all" else tuple(
                c.strip() for c in controllers.split(",") if c.strip())
            changes["controllers"] = rows
            changes["estimated_controllers"] = None  # the same rows on both paths
        cfg = replace(cfg, **changes)  # type: ignore[arg-type]
    except ValueError as exc:
        fail(escape(str(exc)))
    try:
        engine = make_executor(executor, workers, ray_address)
    except ExecutorError as exc:
        fail(escape(str(exc)))

    counts = cell_counts(cfg)
    console.print(f"[bold]myocollab demo[/] ({'quick' if cfg.quick else 'full'}): "
                  + ", ".join(f"{n} {k}" for k, n in counts.items()) + f" cells on {engine.name} executor, "
                  f"{engine.workers} worker(s); cache {escape(str(out / 'cache'))}")
    console.print("  " + ", ".join(f"{k}={v}" for k, v in cfg.to_dict().items()), highlight=False, soft_wrap=True)
    progress, on_update = cell_progress("demo cells", min_interval_s=0.5)

    command = "myocollab demo" + (" --quick" if quick else "") + f" --out {out}"
    t0 = time.perf_counter()
    try:
        with progress:
            result = run_demo(cfg, out, engine, force=force, command=command, on_update=on_update)
    except ExecutorError as exc:
        fail(escape(str(exc)))
    if result.failed:
        err_console.print(f"[bold red]{len(result.failed)} cell(s) did not finish[/] (re-run the same command to "
                          "retry them; finished cells are kept); no report written:")
        for cid, err in result.failed.items():
            err_console.print(f"  [red]-[/] {escape(cid)}: {escape(err)}", highlight=False)
        raise typer.Exit(1)
    console.rule("[bold]myocollab demo")
    for k, v in result.summary["headline"].items():
        console.print(f"  {k}: [bold]{v:.4g}[/]" if isinstance(v, float) else f"  {k}: [bold]{v}[/]")
    run = result.run
    console.print(f"  total time: {time.perf_counter() - t0:.1f} s ({run.get('counts')}; load before "
                  f"{run.get('load_before')}, after {run.get('load_after')})")
    console.print(f"  report: [link=file://{result.report.resolve()}]{result.report}[/link]")

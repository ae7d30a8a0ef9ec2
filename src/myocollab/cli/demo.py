"""CLI command: `myocollab demo` — the whole method in one run."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from myocollab.cli._common import console, fail, seed_everything

#: Rough stage durations (s) on a 2-core machine, used until a run has measured its own.
_DEFAULT_ESTIMATES = {
    True: {"recordings": 10, "force": 60, "skill": 10, "control": 60},
    False: {"recordings": 60, "force": 420, "skill": 30, "control": 300},
}


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Output folder (report.html is written here)."),
    quick: bool = typer.Option(False, "--quick", help="CI-sized protocol (about 3 minutes on 2 cores)."),
    force: bool = typer.Option(False, "--force", help="Redo every stage even when cached outputs match."),
    seed: int = typer.Option(0, "--seed", help="Master seed."),
    arm: str = typer.Option("light", "--arm", help="Participant arm backend: light or myoarm."),
    trials: int | None = typer.Option(None, "--trials", help="Assembly trials per controller (default 30; quick 4)."),
    force_path: str = typer.Option(
        "true", "--force-path",
        help="What the controllers are trained and compared on: 'true' (operator force + sensor noise) or "
             "'estimated' (each participant's calibrated AGA-TGNN in the loop; much slower).",
    ),
) -> None:
    """Run the whole method on simulated participants and write DIR/report.html.

    Simulate recordings -> calibrate and compare force models (Tables 2-3) -> demonstrations and
    skill criteria -> train the controllers -> compare them (Tables 4-5) -> report. Finished stages
    are cached in DIR; a re-run with the same options reuses them and an interrupted run resumes.
    """
    from dataclasses import replace

    from myocollab.experiments.demo import DemoConfig, run_demo
    from myocollab.experiments.stages import Stage, StageResult

    seed_everything(seed)
    try:
        cfg = DemoConfig.quick_config(seed=seed, arm=arm) if quick else DemoConfig(seed=seed, arm=arm)
        if trials is not None:
            cfg = replace(cfg, trials=trials)
        if force_path != cfg.force_path:
            cfg = replace(cfg, force_path=force_path)
    except ValueError as exc:
        fail(str(exc))
    estimates: dict[str, float] = {k: float(v) for k, v in _DEFAULT_ESTIMATES[cfg.quick].items()}
    timing_file = out / "summary.json"
    if timing_file.is_file():
        try:
            for name, entry in json.loads(timing_file.read_text()).get("stages", {}).items():
                if not entry.get("cached"):
                    estimates[name] = float(entry["seconds"])
        except (OSError, ValueError, KeyError):
            pass
    t0 = time.perf_counter()
    n_stages = 4
    counter = {"i": 0}

    def on_start(stage: Stage, cached: bool) -> None:
        counter["i"] += 1
        if cached:
            console.print(f"[dim][{counter['i']}/{n_stages}] {stage.title}: cached, reusing[/]")
        else:
            console.print(f"[bold][{counter['i']}/{n_stages}] {stage.title}[/] "
                          f"(estimate ~{estimates.get(stage.name, 60):.0f} s)")

    def on_done(result: StageResult) -> None:
        if not result.cached:
            console.print(f"    [green]done[/] in {result.seconds:.1f} s")

    command = "myocollab demo" + (" --quick" if quick else "") + f" --out {out}"
    report, results = run_demo(cfg, out, force=force, command=command, on_start=on_start, on_done=on_done)
    headline: dict[str, object] = {}
    for r in results:
        headline.update(r.manifest.get("headline", {}))
    console.rule("[bold]myocollab demo")
    for k, v in headline.items():
        console.print(f"  {k}: [bold]{v:.4g}[/]" if isinstance(v, float) else f"  {k}: [bold]{v}[/]")
    console.print(f"  total time: {time.perf_counter() - t0:.1f} s")
    console.print(f"  report: [link=file://{report.resolve()}]{report}[/link]")

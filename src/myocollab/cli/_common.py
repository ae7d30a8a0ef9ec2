"""Helpers shared by the CLI modules: seeding, console, and error exits."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import typer
from rich.console import Console

console = Console(soft_wrap=True)
err_console = Console(stderr=True, soft_wrap=True)

#: Exit code for invalid input (bad file, failed validation, bad option values).
EXIT_INVALID = 2


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy's legacy global RNG and torch. Only the CLI calls this."""
    random.seed(seed)
    np.random.seed(seed % (2**32))  # noqa: NPY002 - the one place that seeds the legacy global RNG
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass


def fail(message: str, code: int = EXIT_INVALID) -> NoReturn:
    """Print ``message`` in red on stderr and exit with ``code``."""
    err_console.print(f"[bold red]error:[/] {message}")
    raise typer.Exit(code)


#: The arm backends, for every command's ``--arm`` help.
ARM_NAMES_HELP = (
    "light (4-DoF model), myoarm (myo-sim MyoArm, the paper's six electrodes) or myoarm+bra+trilat "
    "(the same arm with two more electrodes: emg7 brachialis, emg8 lateral triceps; docs/myoarm.md)"
)
#: Help of every command's ``--rig`` option.
RIG_HELP = "Rig JSON (rates, safety limits, participant; `myocollab rig write`, docs/rig.md). Default: the built-in rig."


def load_rig(path: Any) -> Any:
    """The :class:`myocollab.rig.Rig` in the JSON file ``path`` (None when ``path`` is None); exit 2 naming a bad file."""
    if path is None:
        return None
    from rich.markup import escape

    from myocollab.rig import Rig

    try:
        return Rig.from_json(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        fail(f"rig file {escape(str(path))} not found")
    except (UnicodeDecodeError, ValueError, TypeError) as exc:
        fail(escape(f"{path}: {exc}"))


def show_recording_warnings(rec: Any, label: str = "") -> None:
    """Print a recording's validation and plausibility warnings (``rec.meta["warnings"]``) on stderr."""
    from rich.markup import escape

    warnings = rec.meta.get("warnings", [])
    if warnings:
        err_console.print(f"[bold yellow]{len(warnings)} warning(s)[/] {escape(label)}".rstrip(), highlight=False)
        for w in warnings:
            err_console.print(f"  [yellow]-[/] {escape(w)}", highlight=False, soft_wrap=True)


def drop_or_refuse_flat(rec: Any, drop: list[str], source: str) -> Any:
    """``rec`` without the EMG channels ``drop``; refuse (exit 2) a channel flat for the whole recording.

    A channel whose signal is constant from the first to the last sample (electrode off, cable
    out) carries nothing a force model could learn from and would be silently fitted as a zero
    input; training on it is refused unless it is dropped with ``--drop-channel NAME``.
    """
    from rich.markup import escape

    from myocollab.data.validate import flat_channels

    if drop:
        try:
            rec = rec.drop_emg(drop)
        except ValueError as exc:
            fail(f"--drop-channel: {escape(source)}: {escape(str(exc))}")
        err_console.print(f"dropped EMG channel(s) {', '.join(drop)} of {escape(source)}", highlight=False)
    flat = [rec.emg_names[j] for j in flat_channels(rec.emg)]
    if flat:
        options = " ".join(f"--drop-channel {n}" for n in flat)
        fail(
            f"{escape(source)}: EMG channel(s) {', '.join(repr(n) for n in flat)} flat for the whole recording "
            f"(constant {', '.join(f'{rec.emg[0, rec.emg_names.index(n)]:.6g}' for n in flat)}); a model cannot "
            f"use it. Fix the electrode, or train without it: {options}"
        )
    return rec


def cell_progress(description: str, min_interval_s: float = 0.2) -> tuple[Any, Any]:
    """A live bar of sweep cells (done / cached / running / failed, the slowest running named).

    Returns ``(progress, on_update)``: use ``with progress:`` around the run and pass
    ``on_update`` (called with a :class:`myocollab.sweep.runner.SweepState`) to the runner;
    updates closer than ``min_interval_s`` are dropped until the last cell finishes.
    """
    import time

    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), TextColumn("{task.fields[info]}"), console=console, transient=False)
    task = progress.add_task(description, total=None, info="")
    last = {"t": 0.0}

    def on_update(state: Any) -> None:
        now = time.monotonic()
        finished = state.count("done", "cached", "failed", "blocked")
        if now - last["t"] < min_interval_s and finished < len(state.cells):
            return
        last["t"] = now
        slow = ", ".join(f"{cid} {s:.0f}s" for cid, s in state.slowest_running(2))
        info = (f"done {state.count('done')} · cached {state.count('cached')} · running {state.count('running')}"
                + (f" · other sweep {state.count('elsewhere')}" if state.count("elsewhere") else "")
                + (f" · [red]failed {state.count('failed', 'blocked')}[/]" if state.count("failed", "blocked") else "")
                + (f" · slowest: {escape(slow)}" if slow else ""))
        progress.update(task, total=len(state.cells), completed=finished, info=info)

    return progress, on_update

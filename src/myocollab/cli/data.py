"""CLI commands: ``myocollab data check`` and ``myocollab data convert``.

(``features`` and ``plot`` are registered onto :data:`app` by ``cli/data_features.py``.)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from myocollab.cli._common import console, err_console, fail
from myocollab.data.columns import ColumnMap

if TYPE_CHECKING:
    from myocollab.data.demos import Demonstration
    from myocollab.data.recording import Recording

app = typer.Typer(no_args_is_help=True)

_FORMAT_HELP = (
    "Input format: auto (by extension/header), csv (the contract, or any CSV with --columns), npz, h5, xdf, "
    "dutra (.mat of dutra-myo-grasp-fsr), atusa (Raw/NN.csv of atusa-myo-grip-ati), jiruifu (folder of "
    "jiruifu-noraxon-elbow-angle)."
)
_COLUMNS_HELP = (
    "Column map for a generic CSV: 'role=col[;col...],...' with roles t, emg, angles, force, fs_hz, e.g. "
    "'t=time,emg=ch1..ch8,angles=,force=Fz'; or a .json file. See docs/data.md."
)
_OUT_FORMATS = ("npz", "h5", "csv")


def _columns(spec: str | None) -> ColumnMap | None:
    if spec is None:
        return None
    try:
        return ColumnMap.from_option(spec)
    except ValueError as e:
        fail(escape(str(e)))


def _summary(rec: Recording, path: str) -> None:
    """Rich summary of a recording: duration, rate, channels, ranges, warnings."""
    console.print(f"[bold]{escape(path)}[/]", soft_wrap=True)
    info = Table(show_header=False)
    info.add_column(style="bold")
    info.add_column()
    info.add_row("samples", f"{rec.n_samples}")
    info.add_row("duration", f"{rec.duration_s:.6g} s (t = {rec.t[0]:.6g} .. {rec.t[-1]:.6g} s)")
    info.add_row("rate", f"{rec.fs_hz:.9g} Hz")
    info.add_row("EMG", f"{rec.n_channels} channel(s) [{rec.units.get('emg', '?')}]")
    info.add_row("angles", "none" if rec.angles is None else f"{rec.angles.shape[1]} [{rec.units.get('angles', '?')}]")
    info.add_row("force", "none" if rec.force is None else f"{rec.force.shape[1]} [{rec.units.get('force', '?')}]")
    for key in ("dataset", "session", "participant", "format"):
        if key in rec.meta:
            info.add_row(key, str(rec.meta[key]))
    console.print(info)
    ranges = Table(title="per-column ranges", title_justify="left")
    for col in ("stream", "column", "unit", "min", "max", "mean", "std"):
        ranges.add_column(col, justify="right" if col in ("min", "max", "mean", "std") else "left")
    for stream, arr, names in (("emg", rec.emg, rec.emg_names), ("angles", rec.angles, rec.angle_names),
                               ("force", rec.force, rec.force_names)):
        if arr is None:
            continue
        for j, name in enumerate(names):
            x = arr[:, j]
            ranges.add_row(stream, name, rec.units.get(stream, "?"), f"{x.min():.5g}", f"{x.max():.5g}",
                           f"{x.mean():.5g}", f"{x.std():.5g}")
    console.print(ranges)
    warnings = rec.meta.get("warnings", [])
    if warnings:
        console.print(f"[bold yellow]{len(warnings)} warning(s):[/]")
        for w in warnings:
            console.print(f"  [yellow]-[/] {escape(w)}", highlight=False, soft_wrap=True)
    else:
        console.print("[green]no warnings[/]")


def _demo_summary(demos: list[Demonstration], path: str) -> None:
    console.print(f"[bold]{escape(path)}[/]: {len(demos)} demonstration(s)", soft_wrap=True)
    table = Table()
    for col in ("demo", "samples", "duration s", "rate Hz", "|F| max N", "|v| max m/s"):
        table.add_column(col, justify="right")
    for d in demos:
        table.add_row(d.demo_id, str(d.n_samples), f"{d.t[-1] - d.t[0]:.4g}", f"{d.fs_hz:.6g}",
                      f"{np.abs(d.force).max():.4g}", f"{np.abs(d.velocity).max():.4g}")
    console.print(table)
    warnings = [w for d in demos for w in d.meta.get("warnings", [])]
    for w in warnings:
        console.print(f"  [yellow]-[/] {escape(w)}", highlight=False, soft_wrap=True)
    if not warnings:
        console.print("[green]no warnings[/]")


@app.command("check")
def check(
    file: Path = typer.Argument(..., help="Recording file (or jiruifu folder) to validate."),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    demos: bool = typer.Option(False, "--demos", help="The file holds demonstrations ([demo,]t,fx,fy,fz,vx,vy,vz)."),
) -> None:
    """Validate a recording and print a summary. Exit 0 when valid, 2 when not."""
    from myocollab.data.io import read_any
    from myocollab.data.validate import RecordingError

    try:
        if demos:
            from myocollab.data.demos import read_demos

            if columns is not None:
                fail("--columns does not apply to demonstrations")
            _demo_summary(read_demos(file), str(file))
        else:
            _summary(read_any(file, format, _columns(columns)), str(file))
    except RecordingError as e:
        fail(f"invalid: {escape(str(e))}")
    console.print(f"[bold green]valid[/]: {escape(str(file))}", soft_wrap=True)


def _out_path(src: Path, out_dir: Path, to: str) -> Path:
    stem = src.name if src.is_dir() else src.stem
    return out_dir / f"{stem}.{to}"


@app.command("convert")
def convert(
    src: Path = typer.Argument(..., help="Input file, or a folder of dutra/atusa files (then OUT is a folder)."),
    out: Path = typer.Argument(..., help="Output file (.npz, .h5 or .csv) or folder."),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    to: str = typer.Option("npz", "--to", help="Output format when OUT is a folder: npz, h5 or csv."),
) -> None:
    """Convert a recording (or a folder of them) to the native format or the CSV contract.

    Validates every input; an invalid input exits 2 and writes nothing for it (other files of a
    folder are still converted; the exit code is 2 if any failed).
    """
    from myocollab.data.io import SOURCE_FORMATS, csv_columns_of, read_any, write_recording
    from myocollab.data.validate import RecordingError

    if format not in SOURCE_FORMATS:
        fail(f"--format {format!r}: use one of {', '.join(SOURCE_FORMATS)}")
    if to not in _OUT_FORMATS:
        fail(f"--to {to!r}: use one of {', '.join(_OUT_FORMATS)}")
    cmap = _columns(columns)
    batch = src.is_dir() and format in ("dutra", "atusa")
    if batch:
        pattern = "*.mat" if format == "dutra" else "*.csv"
        files = sorted(src.rglob(pattern))
        if not files:
            fail(f"{src}: no {pattern} files found for format {format}")
        if out.exists() and not out.is_dir():
            fail(f"{out}: must be a folder when converting a folder")
        failed: list[str] = []
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=console) as progress:
            task = progress.add_task(f"converting {format}", total=len(files))
            for f in files:
                try:
                    rec = read_any(f, format)
                    write_recording(rec, _out_path(f, out, to))
                except RecordingError as e:
                    failed.append(str(e))
                progress.advance(task)
        console.print(f"wrote {len(files) - len(failed)} file(s) to {out}")
        if failed:
            for msg in failed:
                err_console.print(f"[red]-[/] {escape(msg)}", highlight=False, soft_wrap=True)
            fail(f"{len(failed)} of {len(files)} file(s) invalid, not written")
        return
    if not src.exists():
        fail(f"{src}: file not found")
    target = _out_path(src, out, to) if out.is_dir() else out
    try:
        with console.status(f"reading {src}"):
            rec = read_any(src, format, cmap)
        write_recording(rec, target)
    except RecordingError as e:
        fail(f"invalid: {escape(str(e))}")
    except ValueError as e:
        fail(escape(f"cannot write {target}: {e}"))
    warnings = rec.meta.get("warnings", [])
    console.print(f"[green]wrote[/] {escape(str(target))} ({rec.n_samples} samples, {rec.fs_hz:.6g} Hz, "
                  f"{rec.n_channels} EMG ch, {len(warnings)} warning(s))", soft_wrap=True)
    for w in warnings:
        console.print(f"  [yellow]-[/] {escape(w)}", highlight=False, soft_wrap=True)
    if target.suffix.lower() == ".csv":
        from myocollab.data.io import sidecar_path

        console.print(f"names, units, rate and metadata kept in {sidecar_path(target).name}", highlight=False)
        cm = csv_columns_of(rec)
        if not cm.is_contract():
            console.print(f"without the sidecar, read it with --columns \"{cm.to_spec()}\"", highlight=False)


@app.command("coverage")
def coverage(
    calib: Path = typer.Argument(..., help="Calibration recording (the session a force model is fitted on)."),
    against: list[Path] = typer.Option(
        [], "--against", help="Task recording(s) to compare with (repeatable; e.g. assembly trials)."),
    task_participant: int | None = typer.Option(
        None, "--task-participant",
        help="Compare with the postures of the simulated peg-in-hole task's workspace for this participant seed "
             "(inverse kinematics over the task box) instead of / besides --against."),
    arm: str = typer.Option("light", "--arm", help="Arm backend of --task-participant."),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    figure: Path | None = typer.Option(None, "--figure", help="Write the coverage figure (.png/.pdf/.svg)."),
    json_out: Path | None = typer.Option(None, "--json", help="Write the report as JSON."),
    max_outside: float = typer.Option(0.2, "--max-outside", help="Warn when more than this fraction of task "
                                      "samples lies outside the calibrated posture range."),
) -> None:
    """Does CALIB cover the task? Per-angle ranges, fraction of task samples outside, nearest posture.

    Works on any recordings (any channel count; without angles only EMG amplitude and force ranges
    are compared). Exit 0 also when the coverage is poor (the warning names the numbers); exit 2
    on unreadable input.
    """
    from myocollab.atomic import write_json_atomic
    from myocollab.data.coverage import plot_coverage, posture_coverage, recording_coverage
    from myocollab.data.io import read_any
    from myocollab.data.validate import RecordingError

    if not against and task_participant is None:
        fail("give --against TRIALS (repeatable) and/or --task-participant SEED")
    if figure is not None and figure.suffix.lower() not in (".png", ".pdf", ".svg"):
        fail(f"--figure {escape(str(figure))}: use a .png, .pdf or .svg file")
    cmap = _columns(columns)
    try:
        cal = read_any(calib, format, cmap)
        targets = [read_any(p, format, cmap) for p in against]
    except (RecordingError, ValueError, OSError) as e:
        fail(f"invalid: {escape(str(e))}")
    reports = []
    target_angles = None
    try:
        if targets:
            rep = recording_coverage(cal, targets)
            names = ", ".join(p.name for p in against) if len(against) <= 3 else f"{len(against)} recordings"
            reports.append(("recordings " + names, rep))
            if rep.angles is not None:
                target_angles = np.concatenate([t.angles for t in targets if t.angles is not None])
        if task_participant is not None:
            from myocollab.sim.participant import Participant

            if cal.angles is None:
                fail(f"{escape(str(calib))} has no joint angles: --task-participant compares postures")
            person = Participant(task_participant, arm=arm)
            task = person.task_postures()
            if tuple(cal.angle_names) != tuple(person_names := task[1]):
                fail(f"{escape(str(calib))} has angles {list(cal.angle_names)}, the simulated task {list(person_names)}")
            rep = posture_coverage(cal.angles, task[0], cal.angle_names)
            reports.append((f"task workspace of simulated participant {task_participant} ({arm})", rep))
            if target_angles is None:
                target_angles = task[0]
    except ValueError as e:
        fail(escape(str(e)))
    doc = {}
    for title, rep in reports:
        console.print(f"[bold]{escape(str(calib))}[/] against {escape(title)}", soft_wrap=True)
        console.print(rep.markdown(), highlight=False, soft_wrap=True)
        w = rep.warning(max_outside)
        if w:
            console.print(f"[bold yellow]warning:[/] {escape(w)}", highlight=False, soft_wrap=True)
        doc[title] = rep.to_dict()
    if json_out is not None:
        write_json_atomic(json_out, doc)
    if figure is not None:
        plot_coverage(reports[0][1], figure, cal.angles, target_angles, title=f"{calib.name}: {reports[0][0]}")
        console.print(f"figure {escape(str(figure))}", soft_wrap=True)

"""CLI commands: ``myocollab simulate participant``."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from myocollab.cli._common import ARM_NAMES_HELP, console, err_console, fail, seed_everything
from myocollab.config import EMG_FS_HZ

app = typer.Typer(no_args_is_help=True)

_SUFFIXES = (".csv", ".npz", ".h5", ".hdf5")


@app.command("participant")
def participant(
    seed: int = typer.Option(..., "--seed", help="Participant identity (>= 0): same seed, same person."),
    seconds: float = typer.Option(..., "--seconds", help="Session duration, s."),
    out: Path = typer.Option(..., "--out", help="Output file: .csv (with a .csv.json sidecar), .npz or .h5."),
    session: int = typer.Option(0, "--session", help="Session of this person (>= 0): electrode placement, noise."),
    arm: str = typer.Option("light", "--arm", help=f"Arm backend: {ARM_NAMES_HELP}."),
    fs: float = typer.Option(EMG_FS_HZ, "--fs", help="Sample rate, Hz (a multiple of the 100 Hz sharing rate)."),
    plot: Path | None = typer.Option(
        None, "--plot", help="Also draw force, angles and EMG of the first --plot-seconds to this .png/.pdf/.svg."
    ),
    plot_seconds: float = typer.Option(20.0, "--plot-seconds", help="Window of the --plot figure, s."),
    protocol: str = typer.Option(
        "workstation", "--protocol",
        help="workstation: guiding over the assembly task's workspace (sweeps start<->hole, holds, pushes, "
             "roaming); free_guiding: the earlier free guiding around the workspace centre.",
    ),
) -> None:
    """Record one calibration session of a simulated participant (paper section 2.1.1).

    The person guides the robot with forces of varying size (up to ~40 N) and direction (by
    default at the assembly workstation, ``--protocol workstation``); the file holds raw EMG of
    the six muscles (mV), the four joint angles (deg) and the force-sensor reading (N, robot
    base frame).
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from myocollab.data.io import write_recording
    from myocollab.sim.participant import Participant, available_arms

    if out.suffix.lower() not in _SUFFIXES:
        fail(f"--out {escape(str(out))}: unknown extension '{escape(out.suffix)}'; use .csv, .npz or .h5")
    if seed < 0:
        fail(f"--seed must be >= 0, got {seed}")
    if session < 0:
        fail(f"--session must be >= 0, got {session}")
    if not seconds > 0:
        fail(f"--seconds must be > 0, got {seconds}")
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        fail(f"--plot {escape(str(plot))}: use a .png, .pdf or .svg file")
    from myocollab.sim.participant.protocol import PROTOCOLS

    if protocol not in PROTOCOLS:
        fail(f"--protocol {escape(protocol)}: choose one of {', '.join(PROTOCOLS)}")
    if arm not in available_arms():
        fail(f"--arm {escape(arm)}: unknown backend; available: {', '.join(available_arms())}")
    seed_everything(seed)
    try:
        person = Participant(seed, arm=arm)
        person.config.samples_per_solve(fs)
    except ValueError as e:
        fail(escape(str(e)))
    with Progress(
        TextColumn(f"[bold]participant {seed}, session {session}[/]"),
        BarColumn(),
        TextColumn("{task.completed:.1f}/{task.total:.1f} s"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as prog:
        task = prog.add_task("simulate", total=seconds)
        rec = person.simulate_session(
            seconds, session, fs_hz=fs, progress=lambda k, n: prog.update(task, completed=k / fs), protocol=protocol
        )
    try:
        path = write_recording(rec, out)
    except (ValueError, OSError) as e:
        fail(f"cannot write {escape(str(out))}: {escape(str(e))}")
    if plot is not None:
        from myocollab.sim.participant.plot import plot_session

        try:
            plot_session(rec, plot, seconds=plot_seconds)
        except (ValueError, OSError) as e:
            fail(f"cannot draw {escape(str(plot))}: {escape(str(e))}")
        console.print(f"figure {escape(str(plot))}", soft_wrap=True)
    console.print(
        f"wrote {escape(str(path))}: {rec.n_samples} samples at {rec.fs_hz:g} Hz "
        f"({rec.duration_s:g} s), participant {seed}, session {session}, arm {escape(arm)}, protocol {protocol}",
        soft_wrap=True,
    )

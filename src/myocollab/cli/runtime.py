"""CLI commands: ``myocollab runtime ...`` (the online loop) and ``myocollab stream ...`` (LSL publishers).

``runtime run`` drives a robot from LSL streams with a live view; ``runtime replay`` reruns a
recorded session through the same pipeline and checks it reproduces the logged outputs;
``runtime info`` summarises a session file; ``runtime export`` turns its inputs into a
recording; ``runtime default-config`` writes the default configuration.
``stream simulate`` publishes a simulated participant or plays a recording into LSL;
``stream list`` shows the visible streams.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import typer

from myocollab.cli._common import (
    RIG_HELP,
    console,
    err_console,
    fail,
    load_rig,
    seed_everything,
    show_recording_warnings,
)

app = typer.Typer(no_args_is_help=True)
stream_app = typer.Typer(no_args_is_help=True)

#: The configuration shipped with the repository (works against ``stream simulate``).
DEFAULT_CONFIG = Path(__file__).resolve().parents[3] / "configs" / "runtime_default.toml"


def _setup_logging(verbose: bool) -> None:
    from rich.logging import RichHandler

    logger = logging.getLogger("myocollab")
    if not any(isinstance(h, RichHandler) for h in logger.handlers):
        logger.addHandler(RichHandler(console=err_console, show_path=False, rich_tracebacks=False))
    logger.setLevel(logging.DEBUG if verbose else logging.INFO)


def _load_cfg(path: Path | None):  # type: ignore[no-untyped-def]
    from myocollab.runtime.config import RuntimeConfig, load_config

    if path is None:
        return load_config(DEFAULT_CONFIG) if DEFAULT_CONFIG.is_file() else RuntimeConfig()
    try:
        return load_config(path)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))


@app.command("run")
def run(
    config: Path = typer.Option(None, "--config", "-c", help="Runtime configuration (.toml or .json); default: configs/runtime_default.toml."),
    duration: float = typer.Option(None, "--duration", help="Stop after this many seconds (default: until stopped)."),
    record: str = typer.Option(None, "--record", help="Session file to write (overrides record.path; '' disables)."),
    model: Path = typer.Option(
        None, "--model", help="Force model (overrides force.kind/model_path); several joined by commas (A,B,C): a seed "
        "ensemble, the mean of their estimates (issue 12 deviation)."),
    view: bool = typer.Option(True, "--view/--no-view", help="Live terminal view."),
    summary_json: Path = typer.Option(None, "--summary-json", help="Write the run's statistics here (JSON)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
    rig_file: Path = typer.Option(
        None, "--rig", help=RIG_HELP + " Must agree with the config, the model and the checkpoint; stored in the session."),
    realtime_priority: int = typer.Option(
        None, "--realtime-priority",
        help="SCHED_FIFO priority 1..99 for the loop's thread (overrides realtime.priority; 0 = normal scheduler; "
        "needs root or CAP_SYS_NICE, see docs/runtime.md)."),
    rereference_s: float = typer.Option(
        0.0, "--rereference-s",
        help="Session re-reference: the first S seconds are the participant's standard reference movement (robot "
        "stopped); the EMG is then read on the calibration's amplitude scale. Needs a model trained with "
        "`force train --rereference-s`. 0: off."),
) -> None:
    """Run the online loop against LSL streams (Ctrl-C, q or space stops the robot)."""
    from dataclasses import replace

    from rich.live import Live

    from myocollab.runtime.lsl import StreamNotFoundError
    from myocollab.runtime.realtime import RealtimeUnavailable
    from myocollab.runtime.safety import OperatorStop
    from myocollab.runtime.session import KeyStop, install_signal_stop, open_live_session, resolve_record_path
    from myocollab.runtime.view import render

    _setup_logging(verbose)
    cfg = _load_cfg(config)
    if model is not None:
        try:
            cfg = replace(cfg, force=replace(cfg.force, kind="model", model_path=str(model)))
        except ValueError as exc:
            fail(f"--model: {exc}")
    if realtime_priority is not None:
        try:
            cfg = replace(cfg, realtime=replace(cfg.realtime, priority=realtime_priority))
        except ValueError as exc:
            fail(f"--realtime-priority: {exc}")
    if duration is not None and duration <= 0:
        fail(f"--duration must be > 0, got {duration}")
    if rereference_s < 0:
        fail(f"--rereference-s must be >= 0 s (0 = off), got {rereference_s}")
    record_path = resolve_record_path(cfg.record.path if record is None else record)
    rig = load_rig(rig_file)
    operator = OperatorStop()
    restore = install_signal_stop(operator)
    try:
        try:
            if rereference_s:
                console.print(f"[bold]Reference movement:[/bold] perform the standard movement now for {rereference_s:g} s "
                              "(the robot stands still).")
            session = open_live_session(cfg, operator=operator, record_path=record_path, rig=rig,
                                        rereference_s=rereference_s)
        except (StreamNotFoundError, FileNotFoundError, ValueError, FileExistsError, TimeoutError) as exc:
            fail(str(exc))
        keys = KeyStop(operator)
        live = None
        try:
            if view:
                keys.start()
                live = Live(render(None, session.loop.stats, cfg.cycle_s), console=console, refresh_per_second=8, transient=False)
                live.start()
            n = {"k": 0}

            def on_cycle(result) -> None:  # type: ignore[no-untyped-def]
                n["k"] += 1
                if live is not None and n["k"] % cfg.view_every_cycles == 0:
                    live.update(render(result.record, session.loop.stats, cfg.cycle_s))

            try:
                stats = session.loop.run(
                    n_cycles=None if duration is not None else 2**62,
                    duration_s=duration,
                    on_cycle=on_cycle,
                    realtime=cfg.realtime,
                    **cfg.run_options(),
                )
            except RealtimeUnavailable as exc:
                fail(f"realtime.required is set and the system refused real-time scheduling: {exc}")
            if live is not None:
                live.update(render(session.loop.last, stats, cfg.cycle_s))
        finally:
            if live is not None:
                live.stop()
                console.print()
            keys.stop()
            session.close()
    finally:
        restore()
    summ = stats.summary()
    summ["operator_stop"] = operator.reason or None
    summ["record"] = str(record_path) if record_path else None
    comp = summ["compute_ms"]
    assert isinstance(comp, dict)
    console.print(
        f"[bold]{summ['cycles']}[/] cycles, {summ['deadline_misses']} deadline misses "
        f"({summ['deadline_misses_late_start']} started more than half a cycle late), "
        f"compute p50 {comp['p50']:.3f} ms p99 {comp['p99']:.3f} ms max {comp['max']:.3f} ms; "
        f"stops: {summ['flag_counts'] or 'none'}"
    )
    if record_path:
        console.print(f"session recorded to {record_path}")
    if summary_json is not None:
        summary_json.parent.mkdir(parents=True, exist_ok=True)
        summary_json.write_text(json.dumps(summ, indent=2))


@app.command("replay")
def replay(
    file: Path = typer.Argument(..., help="Session file written by `runtime run`."),
    model: Path = typer.Option(
        None, "--model", help="Force model to use instead of the recorded path; several joined by commas (A,B,C): a "
        "seed ensemble."),
    controller: Path = typer.Option(None, "--controller", help="Actor-critic folder instead of the recorded one."),
    atol: float = typer.Option(1e-6, "--atol", help="Largest accepted difference to the logged outputs."),
    out_json: Path = typer.Option(None, "--json", help="Write the comparison here (JSON)."),
) -> None:
    """Rerun a session through the same pipeline as fast as possible and compare with its log."""
    from myocollab.runtime.replay import replay_session

    try:
        res = replay_session(str(file), str(model) if model else None, str(controller) if controller else None)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    ok = res.ok(atol)
    console.print(f"replayed {res.n_cycles} cycles in {res.wall_s:.3f} s ({res.n_cycles / max(res.wall_s, 1e-9):.0f} cycles/s)")
    for name, d in res.max_abs_diff.items():
        console.print(f"  max |logged - replayed| {name:<14} {d:.3g}")
    if out_json is not None:
        out_json.write_text(json.dumps({"n_cycles": res.n_cycles, "max_abs_diff": res.max_abs_diff, "atol": atol, "ok": ok}, indent=2))
    if not ok:
        fail(f"replay differs from the log by more than {atol:g}")
    console.print(f"[green]reproduced to {atol:g}[/]")


@app.command("info")
def info(file: Path = typer.Argument(..., help="Session file.")) -> None:
    """Summarise a session file: cycles, inputs, deadline misses, safety stops."""
    from myocollab.runtime.recorder import read_session
    from myocollab.runtime.safety import Stop

    try:
        s = read_session(file)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    c = s.cycles
    n = s.n_cycles
    console.print(f"[bold]{file}[/]  ({'complete' if s.complete else 'INCOMPLETE: writer did not close'})")
    console.print(f"cycles {n} x {s.cycle_s * 1e3:g} ms = {n * s.cycle_s:.1f} s; created {s.attrs.get('created_utc')}")
    for key, st in s.streams.items():
        console.print(f"stream {key:<7} '{st.name}': {st.samples.shape[0]} rows x {st.n_channels} ch")
    if n:
        comp = (c["t_stage_s"][:, -1] - c["t_stage_s"][:, 0]) * 1e3
        console.print(f"compute ms: p50 {np.percentile(comp, 50):.3f}  p99 {np.percentile(comp, 99):.3f}  max {comp.max():.3f}")
        console.print(f"late cycles (streak > 0): {int(np.count_nonzero(c['late_streak'] > 0))}")
        for flag in Stop:
            if flag:
                k = int(np.count_nonzero(c["flags"] & int(flag)))
                if k:
                    console.print(f"  {flag.name:<20} {k} cycles")


@app.command("export")
def export(
    file: Path = typer.Argument(..., help="Session file."),
    out: Path = typer.Argument(..., help="Recording to write (.h5, .npz or .csv)."),
) -> None:
    """Write a session's inputs (EMG, angles, streamed force) as a recording."""
    from myocollab.data.io import write_recording
    from myocollab.runtime.recorder import read_session

    try:
        rec = read_session(file).to_recording()
        write_recording(rec, out)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    console.print(f"wrote {out} ({rec.n_samples} samples, {rec.duration_s:.1f} s)")


@app.command("default-config")
def default_config(out: Path = typer.Argument(None, help="Write here (default: print).")) -> None:
    """Print or write the default runtime configuration (TOML)."""
    text = DEFAULT_CONFIG.read_text() if DEFAULT_CONFIG.is_file() else ""
    if not text:
        fail(f"default configuration missing: {DEFAULT_CONFIG}")
    if out is None:
        typer.echo(text)
    else:
        if out.exists():
            fail(f"{out} exists; not overwriting")
        out.write_text(text)
        console.print(f"wrote {out}")


@stream_app.command("simulate")
def simulate(
    seed: int = typer.Option(0, "--seed", help="Participant seed (body)."),
    session_seed: int = typer.Option(None, "--session-seed", help="Session seed (default: --seed)."),
    seconds: float = typer.Option(None, "--seconds", help="How long to publish, s (default: 60 for the simulator, the whole file with --file)."),
    file: Path = typer.Option(None, "--file", help="Play this recording (or runtime session file) instead."),
    mode: str = typer.Option("free-guiding", "--mode", help="Hand force: 'free-guiding' (the participant's protocol) or 'pattern' (slow sines)."),
    follow: bool = typer.Option(False, "--follow", help="Move the hand with the runtime's commanded velocity (closed loop) instead of the protocol's admittance."),
    loop: bool = typer.Option(False, "--loop", help="With --file: start again at the end."),
    prefix: str = typer.Option("", "--prefix", help="Prefix for the stream names."),
) -> None:
    """Publish EMG, joint angles and the true force into LSL in real time (loopback)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from myocollab.runtime.safety import OperatorStop
    from myocollab.runtime.session import install_signal_stop

    if seconds is not None and not seconds > 0:
        fail(f"--seconds must be > 0, got {seconds}")
    seed_everything(seed)
    op = OperatorStop()
    restore = install_signal_stop(op)

    class _Ev:
        def is_set(self) -> bool:
            return op.triggered

    try:
        with Progress(TextColumn("[bold]publishing[/]"), BarColumn(), TextColumn("{task.completed:.1f}/{task.total:.1f} s"), TimeElapsedColumn(), console=err_console) as prog:
            task = prog.add_task("pub", total=seconds or 60.0)

            def progress(t: float) -> None:
                prog.update(task, completed=t)

            if file is not None:
                from myocollab.runtime.publish import publish_recording
                from myocollab.runtime.recorder import is_session_file, read_session

                try:
                    if is_session_file(file):
                        rec = read_session(file).to_recording()
                    else:
                        from myocollab.data.io import read_recording

                        rec = read_recording(file)
                except (FileNotFoundError, ValueError) as exc:
                    fail(str(exc))
                show_recording_warnings(rec, f"in {file}")
                prog.update(task, total=seconds or rec.duration_s)
                n = publish_recording(rec, seconds=seconds, loop=loop, stop=_Ev(), prefix=prefix, progress=progress)  # type: ignore[arg-type]
            else:
                from myocollab.runtime.publish import ParticipantPublisher

                try:
                    pub = ParticipantPublisher(seed, seed if session_seed is None else session_seed, mode=mode, follow=follow, prefix=prefix)
                except (ImportError, ValueError) as exc:
                    fail(f"cannot start the simulated participant: {exc}")
                n = pub.run(seconds or 60.0, stop=_Ev(), progress=progress)  # type: ignore[arg-type]
    finally:
        restore()
    console.print(f"published {n} samples" + (f" (stopped: {op.reason})" if op.triggered else ""))


@stream_app.command("list")
def list_streams(timeout: float = typer.Option(1.0, "--timeout", help="Seconds to wait for streams.")) -> None:
    """Show the LSL streams visible on this machine."""
    from myocollab.runtime.lsl import visible_streams

    streams = visible_streams(timeout)
    if not streams:
        console.print("no LSL streams visible")
    for name, typ, ch, rate in streams:
        console.print(f"{name:<28} type {typ:<10} {ch:>3} ch  {rate:g} Hz")

"""CLI commands: ``myocollab rig write``, ``rig show`` and ``rig check`` (the rig of docs/rig.md).

The rig is built here, at the edge, and passed to the commands that take ``--rig FILE``.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape

from myocollab.cli._common import ARM_NAMES_HELP, console, err_console, fail, load_rig
from myocollab.config import (
    ANGLE_FS_HZ,
    CONTROL_CYCLE_S,
    EMG_FS_HZ,
    F_STOP_N,
    MODEL_RATE_HZ,
    PHYSICS_STEP_S,
    V_MAX_M_S,
    WATCHDOG_CYCLES,
)

app = typer.Typer(no_args_is_help=True)


@app.command("write")
def write(
    out: Path = typer.Argument(..., help="Where to write the rig (JSON)."),
    emg_fs_hz: float = typer.Option(EMG_FS_HZ, "--emg-fs", help="EMG sample rate, Hz."),
    angle_fs_hz: float = typer.Option(ANGLE_FS_HZ, "--angle-fs", help="Joint-angle sample rate, Hz."),
    model_rate_hz: float = typer.Option(MODEL_RATE_HZ, "--model-rate", help="Force-model feature rate, Hz."),
    control_cycle_s: float = typer.Option(CONTROL_CYCLE_S, "--cycle", help="Control cycle, s."),
    physics_step_s: float = typer.Option(PHYSICS_STEP_S, "--physics-step", help="Simulated physics step, s."),
    v_max_m_s: float = typer.Option(V_MAX_M_S, "--v-max", help="Per-axis velocity limit, m/s."),
    f_stop_n: float = typer.Option(F_STOP_N, "--f-stop", help="Force that stops motion, N."),
    watchdog_cycles: int = typer.Option(WATCHDOG_CYCLES, "--watchdog-cycles", help="Stale cycles that stop motion."),
    participant: int = typer.Option(0, "--participant", help="Participant seed / number."),
    arm: str = typer.Option("light", "--arm", help=f"Arm backend: {ARM_NAMES_HELP}."),
    session: int = typer.Option(1, "--session", help="Recording session the run uses."),
) -> None:
    """Build a rig (validated: rates nest, limits positive) and write it as JSON."""
    from myocollab.atomic import write_text_atomic
    from myocollab.rig import Rig

    try:
        rig = Rig.build(
            participant_seed=participant, arm=arm, session=session, emg_fs_hz=emg_fs_hz, angle_fs_hz=angle_fs_hz,
            model_rate_hz=model_rate_hz, control_cycle_s=control_cycle_s, physics_step_s=physics_step_s,
            v_max_m_s=v_max_m_s, f_stop_n=f_stop_n, watchdog_cycles=watchdog_cycles,
        )
    except ValueError as exc:
        fail(escape(str(exc)))
    write_text_atomic(out, json.dumps(rig.to_dict(), indent=2) + "\n")
    console.print(escape(rig.describe()), highlight=False)
    console.print(f"[green]wrote[/] {escape(str(out))}", highlight=False)


@app.command("show")
def show(rig_file: Path = typer.Argument(None, help="Rig JSON (default: the built-in rig).")) -> None:
    """Print a rig (validated) in one line and as JSON."""
    from myocollab.rig import Rig

    rig = load_rig(rig_file) if rig_file is not None else Rig()
    console.print(escape(rig.describe()), highlight=False)
    console.print_json(json.dumps(rig.to_dict()))


def _check_artifact(path: Path, rig: Any) -> str:
    """Load the artifact at ``path`` checked against ``rig``; returns what it was."""
    from myocollab.runtime.recorder import is_session_file

    if path.is_dir():
        if (path / "normaliser.json").is_file():
            from myocollab.force.base import ForceEstimator

            ForceEstimator.load(path, rig=rig)
            return "force model"
        from myocollab.control.actor_critic import ImitationActorCritic

        ImitationActorCritic.load(path, rig=rig)
        return "controller checkpoint"
    if path.suffix == ".json":
        from myocollab.skill.criteria import load_criteria

        load_criteria(path, rig=rig)
        return "skill criteria"
    if is_session_file(path):
        from myocollab.runtime.recorder import read_session
        from myocollab.runtime.session import check_session_rig

        check_session_rig(read_session(path), rig)
        return "runtime session log"
    from myocollab.data.io import read_recording

    rec = read_recording(path)
    out = rec.check_rig(rig, what=f"recording {path}", participant=True)
    return "recording" + (f" (down-sampled to {out.fs_hz:g} Hz on use)" if out is not rec else "")


@app.command("check")
def check(
    artifacts: list[Path] = typer.Argument(..., help="Recordings, model or checkpoint folders, criteria JSON, session logs."),
    rig_file: Path = typer.Option(None, "--rig", help="Rig JSON to check against (default: the built-in rig)."),
) -> None:
    """Check that each artifact was made for the rig; exit 2 naming the first mismatch (both values).

    Recordings: EMG rate (a whole-factor down-sampling is accepted, with a notice) and participant
    (seed, arm); force models: EMG and model rates; controller checkpoints: cycle and limits;
    skill criteria: cycle and velocity limit; session logs: timing and limits.
    """
    from myocollab.rig import Rig, RigNotice

    rig = load_rig(rig_file) if rig_file is not None else Rig()
    for path in artifacts:
        if not path.exists():
            fail(f"{escape(str(path))}: not found")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RigNotice)
            try:
                kind = _check_artifact(path, rig)
            except (ValueError, FileNotFoundError) as exc:
                fail(escape(f"{path}: {exc}"))
        for w in caught:
            if issubclass(w.category, RigNotice):
                err_console.print(f"[yellow]notice:[/] {escape(str(w.message))}", highlight=False)
        console.print(f"[green]ok[/] {escape(str(path))}: {kind} fits the rig", highlight=False)

"""CLI commands: ``myocollab skill extract`` and ``myocollab skill score`` (Eq. 11-18)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.markup import escape
from rich.table import Table

from myocollab.cli._common import RIG_HELP, console, fail, load_rig
from myocollab.config import CONTROL_CYCLE_S

if TYPE_CHECKING:
    from myocollab.data.demos import Demonstration
    from myocollab.skill.criteria import SkillCriteria

app = typer.Typer(no_args_is_help=True)

_AXES = ("x", "y", "z")


def _read_demos(path: Path) -> list[Demonstration]:
    from myocollab.data.demos import read_demos
    from myocollab.data.validate import RecordingError

    try:
        demos = read_demos(path)
    except RecordingError as e:
        fail(f"invalid: {escape(str(e))}")
    if not demos:
        fail(f"{path}: holds no demonstrations")
    return demos


def _write_json(obj: dict[str, Any], path: Path) -> None:
    from myocollab.data._atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2) + "\n")


def _criteria_table(c: SkillCriteria) -> Table:
    table = Table(title=f"skill criteria ({c.n_demos} demonstration(s), {c.n_cycles} cycles of {c.dt_s:g} s)")
    table.add_column("criterion")
    for a in _AXES:
        table.add_column(a, justify="right")
    table.add_column("overall", justify="right")
    table.add_row("F_imt \\[N] (Eq. 11)", *(f"{v:.4g}" for v in c.f_imt_n), f"{c.f_imt_overall_n:.4g}")
    table.add_row("V_imt \\[mm/s] (Eq. 14)", *(f"{1e3 * v:.4g}" for v in c.v_imt_m_s), f"{1e3 * c.v_imt_overall_m_s:.4g}")
    table.add_row("P_imt \\[N] (Eq. 14)", *(f"{v:.4g}" for v in c.p_imt_n), f"{c.p_imt_overall_n:.4g}")
    return table


@app.command("extract")
def extract(
    demos: Path = typer.Option(..., "--demos", help="Demonstrations file ([demo,]t,fx,fy,fz,vx,vy,vz; .csv/.npz/.h5)."),
    json_out: Path = typer.Option(..., "--json", help="Where to write the criteria (JSON)."),
    dt: float | None = typer.Option(
        None, "--dt", help=f"Control cycle the criteria are computed at, s (default: the rig's, {CONTROL_CYCLE_S:g})."),
    rig_file: Path | None = typer.Option(None, "--rig", help=RIG_HELP + " Stored in the criteria."),
) -> None:
    """Skill criteria F_imt, V_imt, P_imt (per axis and overall) of a set of demonstrations."""
    from myocollab.rig import Rig
    from myocollab.skill.criteria import extract_skill, save_criteria

    rig = load_rig(rig_file)
    if rig is None and dt is None:
        rig = Rig()  # the built-in rig; with only --dt the criteria store no rig (any cycle the data has)
    items = _read_demos(demos)
    try:
        crit = extract_skill(items, dt, rig=rig)
    except ValueError as e:
        fail(escape(f"{demos}: {e}"))
    save_criteria(crit, json_out, source=str(demos))
    console.print(_criteria_table(crit))
    for a, s in zip(_AXES, crit.f_status, strict=True):
        if s != "ok":
            console.print(f"[yellow]axis {a}: {s} in every demonstration (F_imt set to 0)[/]")
    console.print(f"[green]wrote[/] {escape(str(json_out))}", highlight=False)


def _load_criteria(path: Path, rig: Any = None) -> SkillCriteria:
    import warnings

    from myocollab.rig import RigNotice
    from myocollab.skill.criteria import load_criteria

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RigNotice)  # old criteria: their dt_s is still checked
            return load_criteria(path, rig=rig)
    except FileNotFoundError:
        fail(f"{path}: file not found")
    except ValueError as e:
        fail(escape(f"{path}: {e}"))


@app.command("score")
def score(
    demos: Path = typer.Option(..., "--demos", help="Trials to score (the demonstrations file format)."),
    criteria: Path = typer.Option(..., "--criteria", help="Criteria JSON written by `skill extract`."),
    window: str = typer.Option(
        "cumulative", "--window", help="Span of Eq. 12/15 in the expert reward: 'cumulative' (the trial so far) or a number of cycles."
    ),
    per_axis: bool = typer.Option(False, "--per-axis", help="Score each axis against its own criteria instead of averaging the axes."),
    r_a: float = typer.Option(2.0, "--r-a", help="Auxiliary penalty R_a of Eq. 18."),
    json_out: Path | None = typer.Option(None, "--json", help="Also write the scores as JSON."),
    rig_file: Path | None = typer.Option(None, "--rig", help=RIG_HELP + " Criteria of another cycle or speed limit are refused."),
) -> None:
    """Score trials against criteria: whole-trial comfort/smoothness (Eq. 13/16) and expert reward (Eq. 18)."""
    import numpy as np

    from myocollab.skill.criteria import resample_to_cycle, score_trial
    from myocollab.skill.reward import RewardReading, expert_reward_trace

    try:
        reading = RewardReading.parse(window, per_axis, r_a)
    except ValueError as e:
        fail(escape(f"--window/--r-a: {e}"))
    crit = _load_criteria(criteria, load_rig(rig_file))
    items = _read_demos(demos)
    table = Table(title=f"scores against {criteria.name} (reward reading {reading.name}, R_a={r_a:g})")
    for col in ("trial", "cycles", "comfort R_F", "smoothness R_V", "V*F>0", "mean reward", "final reward"):
        table.add_column(col, justify="right")
    rows: list[dict[str, Any]] = []
    for i, d in enumerate(items):
        label = d.demo_id or f"#{i}"
        try:
            f = resample_to_cycle(d.t, d.force, crit.dt_s)
            v = resample_to_cycle(d.t, d.velocity, crit.dt_s)
            s = score_trial(f, v, crit)
            trace = expert_reward_trace(f, v, crit, reading, dt_s=crit.dt_s).mean(axis=1)
        except ValueError as e:
            fail(escape(f"{demos}, trial {label}: {e}"))
        row = {"trial": label, "cycles": int(f.shape[0]), **s.to_dict(),
               "reward_mean": float(np.mean(trace)), "reward_final": float(trace[-1])}
        rows.append(row)
        table.add_row(label, str(f.shape[0]), f"{s.comfort:.3f}", f"{s.smoothness:.3f}",
                      f"{100 * s.aligned_fraction:.1f} %", f"{row['reward_mean']:.3f}", f"{row['reward_final']:.3f}")
    console.print(table)
    if json_out is not None:
        _write_json({"criteria": str(criteria), "reward_reading": reading.to_json(), "trials": rows}, json_out)
        console.print(f"[green]wrote[/] {escape(str(json_out))}", highlight=False)

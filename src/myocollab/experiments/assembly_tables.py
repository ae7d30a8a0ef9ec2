"""Table 4 and Table 5 of the paper from an ``assembly compare`` result: Markdown, CSV, rows.

Built from the saved result dict only (the report and the CLI print the same rows). Ours is
``mean ± std [95 % CI of the mean]`` with the paper's value in parentheses where the paper has
a value for that row.
"""

from __future__ import annotations

import csv
import io
from typing import Any

from myocollab.config import DEADBAND_DOWN_N
from myocollab.control.registry import CONTROLLER_ORDER, CONTROLLERS

#: The paper's Table 4 (section 4.5), for side-by-side display. Written once.
PAPER_TABLE4: dict[str, dict[str, float]] = {
    "GPRIL": {"comfort": 0.95, "smoothness": 0.94, "time_s": 19.2, "error_mm": 0.62, "success_rate": 0.90},
    "ADC": {"comfort": 1.09, "smoothness": 0.95, "time_s": 18.4, "error_mm": 0.51, "success_rate": 0.933},
    "proposed": {"comfort": 1.12, "smoothness": 1.03, "time_s": 18.1, "error_mm": 0.42, "success_rate": 1.00},
    "ablation": {"comfort": 1.02, "smoothness": 0.93, "time_s": 19.7, "error_mm": 0.61, "success_rate": 0.867},
}
#: The paper's Table 5 (two participants, the proposed model).
PAPER_TABLE5: dict[str, dict[str, float]] = {
    "participant 1": {"comfort": 1.13, "smoothness": 1.01, "time_s": 17.6, "error_mm": 0.47, "success_rate": 1.00},
    "participant 2": {"comfort": 1.09, "smoothness": 1.01, "time_s": 18.3, "error_mm": 0.39, "success_rate": 1.00},
}
METRICS: tuple[str, ...] = ("comfort", "smoothness", "time_s", "error_mm", "success_rate")
METRIC_LABELS: dict[str, str] = {
    "comfort": "Collaborative comfort (Eq. 13)",
    "smoothness": "Collaborative smoothness (Eq. 16)",
    "time_s": "Assembly time (s)",
    "error_mm": "Assembly error (mm)",
    "success_rate": "Assembly success rate",
}

__all__ = ["FORCE_PATH_LABELS", "METRICS", "METRIC_LABELS", "PAPER_TABLE4", "PAPER_TABLE5", "format_stat",
           "protocol_lines", "table4_rows", "table5_rows", "table_csv", "table_markdown"]


def _label(name: str) -> str:
    return CONTROLLERS[name].label if name in CONTROLLERS else name


def format_stat(stat: dict[str, Any], metric: str) -> str:
    """``mean ± std [95 % CI]`` of one metric's statistics (a percentage for the success rate)."""
    m = stat.get("mean")
    if m is None:
        return "n/a"
    if metric == "success_rate":
        return f"{100 * m:.1f}%"
    sd = stat.get("std")
    lo, hi = stat.get("ci_low"), stat.get("ci_high")
    digits = 2 if metric in ("time_s", "error_mm", "comfort", "smoothness") else 3
    s = f"{m:.{digits}f}"
    if sd is not None:
        s += f" ± {sd:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"
    return s


def _cell(stat: dict[str, Any], metric: str, paper: float | None) -> str:
    txt = format_stat(stat, metric)
    if paper is not None:
        txt += f" ({100 * paper:.1f}%)" if metric == "success_rate" else f" ({paper:g})"
    return txt


def table4_rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Table 4 as (columns, rows): one row per metric, ours with the paper's value in parentheses."""
    p1 = result["participants"]["1"]
    names = [n for n in CONTROLLER_ORDER if n in p1["controllers"]]
    rows = [[METRIC_LABELS[m], *[_cell(p1["controllers"][n]["summary"][m], m, PAPER_TABLE4.get(n, {}).get(m))
                                 for n in names]] for m in METRICS]
    rows.append(["Safety stops / non-finite commands", *[
        f"{p1['controllers'][n]['summary'].get('n_safety_stop', 0)} / {p1['controllers'][n]['summary'].get('n_nonfinite_commands', 0)}"
        for n in names]])
    return ["Metric", *[_label(n) for n in names]], rows


def table5_rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Table 5 as (columns, rows): per participant, the controllers named in ``protocol["table5_controllers"]``.

    Empty rows for participant 1 alone (that is Table 4).
    """
    rows = []
    names = result["protocol"].get("table5_controllers", ["proposed"])
    if len(result["participants"]) > 1 or "1" not in result["participants"]:
        for key, part in result["participants"].items():
            paper5 = PAPER_TABLE5.get(f"participant {key}", {})
            for name in names:
                if name not in part["controllers"]:
                    continue
                s = part["controllers"][name]["summary"]
                ref = paper5 if name == "proposed" else {}
                rows.append([f"{key} (seed {part['participant_seed']})", _label(name), part["force_path"],
                             *[_cell(s[m], m, ref.get(m)) for m in METRICS]])
    return ["Participant", "controller", "force path", *[METRIC_LABELS[m] for m in METRICS]], rows


def _table4_markdown(result: dict[str, Any]) -> list[str]:
    proto = result["protocol"]
    p1 = result["participants"]["1"]
    cols, rows = table4_rows(result)
    lines = [f"### Table 4 — {proto['trials']} trials per controller, participant 1, force path: {p1['force_path']}",
             "", "Ours: mean ± std [95 % CI of the mean]; paper value in parentheses. "
             "Time and error over successful trials. "
             f"Training budget {proto.get('budget', '?')}, seed {proto.get('seed', '?')}, "
             f"reward reading {proto.get('reward_reading', '?')}.", "",
             "| " + " | ".join(cols) + " |", "|---|" + "---|" * (len(cols) - 1)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines.append("")
    return lines


#: Force path -> its label in the saved result (each participant's ``force_path`` and ``training_force_path``,
#: written by ``assembly_compare``; here also ``protocol["train_force_path"]`` in words).
FORCE_PATH_LABELS: dict[str, str] = {"true": "true force + sensor noise", "estimated": "estimated (EMG force model)"}


def _by_participant(values: dict[str, str]) -> str:
    """One value if every participant has it, else ``participant K: value`` for each."""
    if len(set(values.values())) == 1:
        return next(iter(values.values()))
    return "; ".join(f"participant {k}: {v}" for k, v in values.items())


def _calibration_items(cal: dict[str, Any]) -> list[str]:
    """The calibration record (``calibration_record``) in words; unknown keys as ``key: value``."""
    items: list[str] = []
    rest = dict(cal)
    if "seconds" in rest:
        items.append(f"{float(rest.pop('seconds')):g} s session")
    if "protocol" in rest:
        items.append(f"{rest.pop('protocol')} protocol")
    if "seeds" in rest:
        items.append(f"an ensemble of {int(rest.pop('seeds'))} AGA-TGNN seeds per participant (estimates averaged)")
    if "rehearsal_trials" in rest:
        n = int(rest.pop("rehearsal_trials"))
        base = rest.pop("rehearsal_seed_base", None)
        seeds = f", episode seeds {base} + i" if base is not None else ""
        items.append(f"{n} rehearsal trials (reference follower on the true force{seeds}) trained on beside the session")
    rest.pop("force_models", None)  # a line of its own
    items += [f"{k}: {v}" for k, v in rest.items()]
    return items


#: The run's settings in ``protocol`` and their words in the Protocol list's "Run:" line, in order.
_RUN_WORDS: tuple[tuple[str, str], ...] = (("trials", "{} trials per controller"), ("budget", "training budget {}"),
                                           ("seed", "training seed {}"), ("reward_reading", "reward reading {}"))


def protocol_lines(result: dict[str, Any]) -> list[str]:
    """The run's protocol in words, as a Markdown list (``### Protocol``), from the saved result only.

    States the arm, the force path of the trials and of the training, the trials and training budget,
    and each documented deviation stored in ``result["protocol"]`` (``descent_deadband``,
    ``deadband_in_training``, ``force_lowpass``, ``lowpass_in_training``, ``policy_damping``,
    ``calibration``, ``train_force_path``), each only when present, so that two runs' Markdown can be told apart and an
    older result without these keys still renders (fewer lines). Empty when nothing is known.
    """
    proto: dict[str, Any] = result.get("protocol", {})
    parts: dict[str, Any] = result.get("participants", {})
    items: list[str] = []
    if "arm" in proto:
        items.append(f"Participant arm: {proto['arm']}")
    paths = {k: str(p["force_path"]) for k, p in parts.items() if "force_path" in p}
    if paths:
        items.append(f"Force path in the trials: {_by_participant(paths)}")
    train = {k: str(p.get("training_force_path", p["force_path"])) for k, p in parts.items() if "force_path" in p}
    if train != paths or "train_force_path" in proto:
        what = _by_participant(train) if train else FORCE_PATH_LABELS.get(proto["train_force_path"], proto["train_force_path"])
        items.append(f"Force path in training (a deviation): {what}; the learned controllers are trained on it, "
                     "the trials run on the path above")
    run = [words.format(proto[key]) for key, words in _RUN_WORDS if key in proto]
    if run:
        items.append("Run: " + ", ".join(run))
    db = proto.get("descent_deadband")
    if db:
        down = float(db.get("down_n", DEADBAND_DOWN_N))  # older results: the default onset
        lat = float(db["lateral_n"])
        items.append(f"Descent deadband (a deviation): while the operator pushes down, lateral forces up to {lat:g} N "
                     f"are removed (larger ones reduced by {lat:g} N); it starts at a {down:g} N downward push and "
                     f"is full at {2 * down:g} N; every controller sees the force through it in the trials")
    if proto.get("deadband_in_training"):
        items.append("Deadband in training (a further deviation): the learned controllers are also trained seeing "
                     "the force through the descent deadband")
    lp = proto.get("force_lowpass")
    if lp:
        axes = ", ".join(str(lp.get("axes", "xyz")))
        items.append(f"Force low-pass (a deviation): first-order, time constant {float(lp['tau_s']):g} s on the "
                     f"{axes} axes (before the deadband); every controller sees the force through it in the trials")
    if proto.get("lowpass_in_training"):
        items.append("Low-pass in training (a further deviation): the learned controllers are also trained seeing "
                     "the force through the low-pass")
    dmp = proto.get("policy_damping")
    if dmp:
        who = ", ".join(str(c) for c in dmp.get("controllers", ["proposed"]))
        items.append(f"Policy damping (a deviation): {who} evaluated with {float(dmp['scale']):g} x ADC's derivative "
                     "term (Eq. 28's k_d dF/dt) added to its command; training unchanged")
    cal = proto.get("calibration")
    if cal:
        cal_items = _calibration_items(cal)
        if cal_items:
            items.append("Calibration (options that differ from the defaults): " + "; ".join(cal_items))
        models = cal.get("force_models")
        if models:
            per = "; ".join(f"participant {k}: " + ", ".join(f"`{m}`" for m in ms)
                            + (f" ({len(ms)}-seed ensemble, estimates averaged)" if len(ms) > 1 else "")
                            for k, ms in models.items())
            items.append(f"Force models (saved folders, --force-model): {per}")
    if not items:
        return []
    return ["### Protocol", "", *[f"- {it}" for it in items], ""]


def table_markdown(result: dict[str, Any]) -> str:
    """Table 4 (and Table 5) as Markdown: ours (mean ± std [95 % CI]) beside the paper's, then the protocol."""
    lines: list[str] = []
    if "1" in result["participants"]:  # a run of other participants only (e.g. 4, 5, 6) has no Table 4
        lines += _table4_markdown(result)
    cols5, rows5 = table5_rows(result)
    if rows5:
        lines += ["### Table 5 — per simulated participant (paper values for the proposed model)", "",
                  "| " + " | ".join(cols5) + " |", "|---|" + "---|" * (len(cols5) - 1)]
        lines += ["| " + " | ".join(r) + " |" for r in rows5]
        lines.append("")
    lines += protocol_lines(result)
    return "\n".join(lines) + "\n"


def table_csv(result: dict[str, Any]) -> str:
    """One row per (participant, controller, metric): ours and the paper's value."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["participant", "controller", "metric", "mean", "std", "ci_low", "ci_high", "n", "paper"])
    for key, part in result["participants"].items():
        for name, c in part["controllers"].items():
            for m in METRICS:
                s = c["summary"][m]
                if key == "1":
                    paper = PAPER_TABLE4.get(name, {}).get(m)
                else:
                    paper = PAPER_TABLE5.get(f"participant {key}", {}).get(m) if name == "proposed" else None
                w.writerow([key, name, m, s["mean"], s["std"], s["ci_low"], s["ci_high"], s["n"], paper])
    return buf.getvalue()

"""Aggregation of a sweep's cells: Table 3 over participants, Table 5 for N participants, a figure.

Statistics (the participant is the unit, as in a study over people):

* **Table 3 over participants** — per force model, axis and metric: each participant's value is
  the mean over the training seeds (FOS and ridge are deterministic: one fit); across
  participants, the mean, the sample standard deviation and the 95 % t-interval of the mean of
  those per-participant values (:func:`myocollab.control.evaluation.mean_ci`).
* **Table 3 per participant** — mean ± std over seeds.
* **Table 5** — per participant, controller and force path: the trials of every seed pooled and
  summarised as in Table 4 (:func:`myocollab.control.evaluation.summarise`); then one row per
  controller and path across participants (mean, std, 95 % CI of the per-participant means).

Everything here reads the committed cell results only; ``summary.json`` holds no wall time, so
it is byte-identical for the same config whatever ran it.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.atomic import atomic_path, write_json_atomic, write_text_atomic
from myocollab.sweep.cache import CellCache
from myocollab.sweep.cells import Cell
from myocollab.sweep.config import ParticipantSpec, SweepSpec

__all__ = ["FORCE_METRICS", "aggregate"]

#: Table 3 columns (absolute error per axis, N; R² unitless).
FORCE_METRICS: tuple[str, ...] = ("median_error", "mean_error", "max_error", "rmse", "r2")
_FORCE_LABELS = {"median_error": "Median (N)", "mean_error": "Mean (N)", "max_error": "Max (N)",
                 "rmse": "RMSE (N)", "r2": "R²"}


def _label(p: Mapping[str, Any]) -> str:
    return ParticipantSpec(int(p["seed"]), str(p["arm"]), str(p["protocol"])).label


def _stat(values: Sequence[float]) -> dict[str, Any]:
    from myocollab.control.evaluation import mean_ci

    return dict(mean_ci(list(values)))


def _fmt(s: Mapping[str, Any], digits: int = 3, ci: bool = True) -> str:
    if s.get("mean") is None:
        return "n/a"
    txt = f"{s['mean']:.{digits}f}"
    if s.get("std") is not None:
        txt += f" ± {s['std']:.{digits}f}"
        if ci and s.get("ci_low") is not None:
            txt += f" [{s['ci_low']:.{digits}f}, {s['ci_high']:.{digits}f}]"
    return txt


def _fmt_rate(s: Mapping[str, Any]) -> str:
    """A success rate across participants in percent: mean ± std [95 % CI]."""
    if s.get("mean") is None:
        return "n/a"
    txt = f"{100 * s['mean']:.1f}%"
    if s.get("std") is not None:
        txt += f" ± {100 * s['std']:.1f} [{100 * s['ci_low']:.1f}, {100 * s['ci_high']:.1f}]"
    return txt


def _force_tables(spec: SweepSpec, results: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    assert spec.force is not None
    over: list[dict[str, Any]] = []
    per: list[dict[str, Any]] = []
    for model in spec.force.models:
        mine = [r for r in results if r["model"] == model]
        if not mine:
            continue
        axes = list(mine[0]["metrics"])
        display = mine[0]["display_name"]
        for axis in axes:
            row: dict[str, Any] = {"model": model, "display_name": display, "axis": axis}
            pmeans: dict[str, list[float]] = {m: [] for m in FORCE_METRICS}
            for p in spec.participants:
                runs = [r for r in mine if r["participant"] == p.to_dict()]
                if not runs:
                    continue
                prow: dict[str, Any] = {"participant": p.label, "model": model, "display_name": display,
                                        "axis": axis, "seeds": [r["seed"] for r in runs]}
                for m in FORCE_METRICS:
                    vals = [float(r["metrics"][axis][m]) for r in runs]
                    prow[m] = _stat(vals)
                    pmeans[m].append(float(np.mean(vals)))
                per.append(prow)
            for m in FORCE_METRICS:
                row[m] = _stat(pmeans[m])
            row["n_participants"] = len(pmeans[FORCE_METRICS[0]])
            over.append(row)
    return over, per


def _table5(spec: SweepSpec, results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    from myocollab.control.evaluation import TrialResult, summarise
    from myocollab.experiments.assembly_tables import METRICS

    assert spec.control is not None
    rows: list[dict[str, Any]] = []
    for path in spec.control.force_paths:
        for name in spec.control.controllers:
            pvals: dict[str, list[float]] = {m: [] for m in METRICS}
            for p in spec.participants:
                runs = [r for r in results if r["participant"] == p.to_dict() and r["controller"] == name
                        and r["force_path"] == path]
                if not runs:
                    continue
                trials = [TrialResult(**t) for r in runs for t in r["trials"]]
                s = summarise(trials)
                rows.append({"participant": p.label, "controller": name, "force_path": path,
                             "seeds": [r["seed"] for r in runs], "summary": s})
                for m in METRICS:
                    if s[m]["mean"] is not None:
                        pvals[m].append(float(s[m]["mean"]))
            n = sum(1 for r in rows if r["controller"] == name and r["force_path"] == path)
            if n:
                rows.append({"participant": f"all ({n})", "controller": name, "force_path": path,
                             "summary": {m: _stat(pvals[m]) for m in METRICS}, "n_participants": n})
    return rows


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _csv(rows: list[dict[str, Any]], keys: Sequence[str], metrics: Sequence[str], nested: str | None = None) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([*keys, "metric", "mean", "std", "ci_low", "ci_high", "n"])
    for r in rows:
        src = r[nested] if nested else r
        for m in metrics:
            s = src[m]
            w.writerow([*[r.get(k, "") for k in keys], m, s.get("mean"), s.get("std"), s.get("ci_low"),
                        s.get("ci_high"), s.get("n")])
    return buf.getvalue()


def _figure(spec: SweepSpec, per: list[dict[str, Any]], t5: list[dict[str, Any]], force: list[dict[str, Any]],
            path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = int(bool(per)) + int(bool(t5))
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 4.0), squeeze=False)
    labels = [p.label for p in spec.participants]
    x = np.arange(len(labels))
    k = 0
    if per:
        ax = axes[0][k]
        k += 1
        models = list(dict.fromkeys(r["model"] for r in per))
        width = 0.8 / max(1, len(models))
        for j, model in enumerate(models):
            ys = []
            xj = x + (j - (len(models) - 1) / 2) * width
            for i, p in enumerate(spec.participants):
                # one value per seed: the mean absolute error averaged over axes
                seeds = [float(np.mean([m["mean_error"] for m in r["metrics"].values()])) for r in force
                         if r["model"] == model and r["participant"] == p.to_dict()]
                ys.append(float(np.mean(seeds)) if seeds else np.nan)
                if len(seeds) > 1:
                    ax.plot([xj[i]] * len(seeds), seeds, "k.", ms=4)
            name = next(r["display_name"] for r in per if r["model"] == model)
            ax.bar(xj, ys, width, label=name)
        ax.set_xticks(x, labels)
        ax.set_xlabel("participant")
        ax.set_ylabel("mean abs. error, mean of axes (N)")
        ax.set_title("Force estimation per participant (test session)\nbar: mean over seeds; dots: each seed",
                     fontsize=10)
        ax.legend(fontsize=8)
    if t5:
        ax = axes[0][k]
        combos = list(dict.fromkeys((r["controller"], r["force_path"]) for r in t5 if not r["participant"].startswith("all")))
        width = 0.8 / max(1, len(combos))
        for j, (name, fp) in enumerate(combos):
            ys = []
            for lab in labels:
                s = [r["summary"]["success_rate"]["mean"] for r in t5
                     if r["controller"] == name and r["force_path"] == fp and r["participant"] == lab]
                ys.append(100.0 * s[0] if s and s[0] is not None else np.nan)
            ax.bar(x + (j - (len(combos) - 1) / 2) * width, ys, width, label=f"{name} ({fp} force)")
        ax.set_xticks(x, labels)
        ax.set_xlabel("participant")
        ax.set_ylabel("assembly success rate (%)")
        ax.set_ylim(0, 105)
        ax.set_title("Controllers per participant\n(trials of all seeds pooled)", fontsize=10)
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def aggregate(
    spec: SweepSpec,
    cells: Sequence[Cell],
    statuses: Mapping[str, str],
    cache: CellCache,
    out_dir: Path,
    *,
    figure: bool = True,
) -> dict[str, Any]:
    """Build the tables, the figure and ``summary.json`` in ``out_dir`` from the committed cells.

    Returns
    -------
    dict
        The summary (also written to ``out_dir/summary.json``).
    """
    from myocollab.experiments.assembly_tables import METRIC_LABELS, METRICS, format_stat

    results: dict[str, list[dict[str, Any]]] = {"recordings": [], "force": [], "controller": []}
    for c in cells:
        if cache.has(c.key):
            results[c.kind].append(cache.entry(c.key)["result"])
    failed = sorted(cid for cid, s in statuses.items() if s in ("failed", "blocked"))
    summary: dict[str, Any] = {
        "sweep": spec.to_dict(),
        "n_cells": len(cells),
        "complete": not failed and all(cache.has(c.key) for c in cells),
        "failed": failed,
        "cells": {c.id: c.key for c in cells},
        "coverage_outside_any": {_label(r["participant"]): r["coverage"]["angles"]["outside_any"]
                                 if r["coverage"].get("angles") else None for r in results["recordings"]},
    }
    files: list[str] = []
    per: list[dict[str, Any]] = []
    t5: list[dict[str, Any]] = []
    if spec.force is not None and results["force"]:
        over, per = _force_tables(spec, results["force"])
        summary["table3"] = over
        summary["table3_per_participant"] = per
        n_p = len(spec.participants)
        md = (f"### Table 3 over participants — {spec.name}: absolute error per axis on each participant's test "
              f"session, N; per participant the mean over seeds {list(spec.seeds)}, then mean ± std "
              f"[95 % CI of the mean] across {n_p} participants\n\n")
        md += _md_table(["Model", "Axis", *[_FORCE_LABELS[m] for m in FORCE_METRICS], "participants"],
                        [[r["display_name"], r["axis"], *[_fmt(r[m]) for m in FORCE_METRICS], str(r["n_participants"])]
                         for r in over])
        md += "\n### Per participant: mean ± std over seeds\n\n"
        md += _md_table(["Participant", "Model", "Axis", *[_FORCE_LABELS[m] for m in FORCE_METRICS], "seeds"],
                        [[r["participant"], r["display_name"], r["axis"], *[_fmt(r[m], ci=False) for m in FORCE_METRICS],
                          str(len(r["seeds"]))] for r in per])
        write_text_atomic(out_dir / "table3.md", md)
        write_text_atomic(out_dir / "table3.csv", _csv(over, ["model", "axis", "n_participants"], FORCE_METRICS))
        write_text_atomic(out_dir / "table3_per_participant.csv",
                          _csv(per, ["participant", "model", "axis"], FORCE_METRICS))
        files += ["table3.md", "table3.csv", "table3_per_participant.csv"]
    if spec.control is not None and results["controller"]:
        t5 = _table5(spec, results["controller"])
        summary["table5"] = t5
        md = (f"### Table 5 for {len(spec.participants)} participants — {spec.name}: per participant the "
              f"{spec.control.trials} trials of each of seeds {list(spec.seeds)} pooled (mean ± std [95 % CI]); "
              "'all' rows: mean ± std [95 % CI] of the per-participant means. Time and error over successful "
              f"trials; budget '{spec.control.budget}'.\n\n")
        md += _md_table(["Participant", "Controller", "Force path", *[METRIC_LABELS[m] for m in METRICS]],
                        [[r["participant"], r["controller"], r["force_path"],
                          *[_fmt_rate(r["summary"][m]) if r["participant"].startswith("all") and m == "success_rate"
                            else format_stat(r["summary"][m], m) for m in METRICS]] for r in t5])
        write_text_atomic(out_dir / "table5.md", md)
        write_text_atomic(out_dir / "table5.csv", _csv(t5, ["participant", "controller", "force_path"], METRICS,
                                                        nested="summary"))
        files += ["table5.md", "table5.csv"]
    if figure and (per or t5):
        _figure(spec, per, t5, results["force"], out_dir / "figure_participants.png")
        files.append("figure_participants.png")
    summary["files"] = files
    write_json_atomic(out_dir / "summary.json", summary, sort_keys=True, default=None)
    return summary

"""``myocollab demo``: the paper's whole protocol on simulated participants, as one report.

The demo is a small graph of sweep cells (:mod:`myocollab.sweep.cells`) run on the sweep
engine's executor (:func:`myocollab.sweep.runner.run_cells`; a local process pool by default,
``--workers`` processes, or Ray), cached by key in ``OUT/cache`` so a re-run reuses every
finished cell and an interrupted run resumes:

1. ``rec/p<k>`` — each participant's workstation calibration session (section 2.1.1, issue 12)
   and a separate test session, and the calibration's posture coverage of the task.
2. ``force/p1/<model>/s<seed>`` — the force models calibrated on participant 1 and tested on
   the test session (Tables 2-3, Figures 9-11); ``force/p<k>/aga-tgnn/s<seed>`` for the other
   participants (their own calibration, in the loop on their estimated path).
3. ``skill/demos`` — the leader-follower demonstrations and their skill criteria, computed
   once: the report shows them and every controller cell is rewarded with them.
4. ``ctrl/p<k>/<controller>/<path>/s<seed>`` — each controller trained and evaluated on the
   same seeded trials, on the estimated-force path (the participant's own calibrated AGA-TGNN
   in the loop, the headline: issue 12) and on the true force (Tables 4-5, Figures 12-13).

The driver then builds the tables and figures from the committed cell outputs only and writes
``report.html``, ``summary.json`` (deterministic: byte-identical for any executor, worker count
or completion order) and ``run.json`` (wall times, executor, load). This module only wires; the
algorithms live in their packages.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.atomic import write_json_atomic
from myocollab.sweep.cells import Cell, CellGraph

__all__ = ["PAPER_ROWS", "DemoConfig", "DemoRun", "build_cells", "load_summary", "run_demo"]

#: The paper's Table 4 rows plus the paper-literal learner (faithful first): the full demo's default.
PAPER_ROWS: tuple[str, ...] = ("GPRIL", "ADC", "proposed", "proposed-literal", "ablation")
#: Every row of the registry (the deviations as well): ``--controllers all``.
ALL_ROWS: tuple[str, ...] = ("GPRIL", "ADC", "proposed", "proposed-literal", "ablation", "no-bc", "SAC", "bc-only")
FORCE_PATHS: tuple[str, ...] = ("estimated", "true")
_PATH_LABEL = {"estimated": "estimated force (the participant's calibrated AGA-TGNN on the simulated EMG)",
               "true": "true force + sensor noise"}


@dataclass(frozen=True)
class DemoConfig:
    """Budget and seeds of one demo run (every field is printed in the report).

    Attributes
    ----------
    quick : bool
        The CI-sized protocol (one participant, short sessions, one seed, few trials).
    seed : int
        Master seed: force-model and controller training seeds start at it; the demonstrations
        use ``seed + 1000``. Participants are seeds 1..P (as in ``assembly compare``).
    participants : int
        Simulated participants (the paper's Table 5 has two).
    train_s, test_s : float
        Calibration (workstation protocol) and test session lengths per participant, s.
    force_seeds : int
        Training seeds per neural force model of participant 1 (mean +- std in Tables 2-3);
        the other participants' AGA-TGNN uses the first.
    force_epochs : int
        Epoch cap per neural force model (early stopping may end sooner); the same for every
        model, no wall-clock cap (results do not depend on machine load).
    n_demos : int
        Leader-follower demonstrations for the skill criteria.
    trials : int
        Assembly trials per controller and force path (Table 4).
    control_budget : str
        Training budget of the learned controllers (``myocollab.control.registry.BUDGETS``).
    arm : str
        Participant arm backend (``"light"`` or ``"myoarm"``); used by the recordings and the
        assembly environment alike.
    force_paths : tuple of str
        ``"estimated"`` and/or ``"true"``; the estimated path is shown first.
    controllers : tuple of str
        Table 4 rows of participant 1 on the true force.
    estimated_controllers : tuple of str or None
        Table 4 rows of participant 1 on the estimated force (None: the same as ``controllers``;
        the quick protocol keeps ADC and the proposed controller, issue 12's two target rows).
    table5_controllers : tuple of str
        Rows of participants 2..P (Table 5).
    """

    quick: bool = False
    seed: int = 0
    participants: int = 2
    train_s: float = 300.0
    test_s: float = 120.0
    force_seeds: int = 3
    force_epochs: int = 30
    n_demos: int = 10
    trials: int = 30
    control_budget: str = "quick"
    arm: str = "light"
    force_paths: tuple[str, ...] = FORCE_PATHS
    controllers: tuple[str, ...] = PAPER_ROWS
    estimated_controllers: tuple[str, ...] | None = None
    table5_controllers: tuple[str, ...] = ("proposed", "ADC")
    rig: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        from myocollab.control.registry import BUDGETS, CONTROLLER_ORDER
        from myocollab.rig import Rig

        if self.rig is not None:  # validated once here; each cell then takes it with its own participant
            object.__setattr__(self, "rig", Rig.from_dict(dict(self.rig)).to_dict())

        for fname in ("controllers", "estimated_controllers", "table5_controllers"):
            rows = getattr(self, fname)
            if rows is None and fname == "estimated_controllers":
                continue
            unknown = [c for c in rows if c not in CONTROLLER_ORDER]
            if unknown or not rows or len(set(rows)) != len(rows):
                raise ValueError(f"DemoConfig.{fname}: unknown, repeated or empty {unknown or list(rows)}; "
                                 f"choose from {list(CONTROLLER_ORDER)}")
        if self.participants < 1:
            raise ValueError(f"DemoConfig.participants must be >= 1, got {self.participants}")
        if self.train_s <= 0 or self.test_s <= 0:
            raise ValueError("DemoConfig.train_s and test_s must be > 0")
        if self.force_seeds < 1 or self.trials < 1 or self.n_demos < 1 or self.force_epochs < 1:
            raise ValueError("DemoConfig.force_seeds, force_epochs, trials and n_demos must be >= 1")
        bad = [p for p in self.force_paths if p not in FORCE_PATHS]
        if bad or not self.force_paths or len(set(self.force_paths)) != len(self.force_paths):
            raise ValueError(f"DemoConfig.force_paths must be 'estimated' and/or 'true', got {list(self.force_paths)}")
        if self.control_budget not in BUDGETS:
            raise ValueError(f"DemoConfig.control_budget must be one of {sorted(BUDGETS)}, got {self.control_budget!r}")

    @classmethod
    def quick_config(cls, seed: int = 0, arm: str = "light") -> DemoConfig:
        """The CI protocol (about 2 minutes on 2 cores)."""
        return cls(quick=True, seed=seed, participants=1, train_s=60.0, test_s=30.0, force_seeds=1,
                   force_epochs=4, n_demos=3, trials=4, control_budget="smoke", arm=arm,
                   controllers=("GPRIL", "ADC", "proposed", "ablation"), estimated_controllers=("ADC", "proposed"))

    def rows(self, path: str) -> tuple[str, ...]:
        """Table 4 rows (participant 1) on force path ``path``."""
        if path == "estimated" and self.estimated_controllers is not None:
            return self.estimated_controllers
        return self.controllers

    @property
    def force_seed_list(self) -> list[int]:
        return [self.seed + i for i in range(self.force_seeds)]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["rig"] is None:  # the built-in rig: not listed, so default runs keep their summary
            del d["rig"]
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


# ---------------------------------------------------------------------------- the cell graph
#: Rough cell times (s, one core, full protocol) used only to order ready cells (longest path first).
_EST_S = {"recordings": 25.0, "skill": 3.0, "fos": 3.0, "ridge": 3.0, "force": 40.0, "ADC": 15.0, "GPRIL": 25.0,
          "bc-only": 30.0, "learned": 60.0}


def _estimate(cell: Cell) -> float:
    if cell.kind == "force":
        return _EST_S.get(str(cell.config["model"]), _EST_S["force"])
    if cell.kind == "controller":
        name = str(cell.config["controller"])
        base = _EST_S.get(name, _EST_S["learned"])
        return base * (1.5 if cell.config["force_path"] == "estimated" else 1.0)
    return _EST_S.get(cell.kind, 10.0)


def _with_priorities(cells: list[Cell]) -> list[Cell]:
    """Each cell's priority = its estimated time plus the longest estimated chain below it."""
    from dataclasses import replace

    below: dict[str, list[str]] = {c.id: [] for c in cells}
    for c in cells:
        for _, uid in c.upstream:
            below[uid].append(c.id)
    by_id = {c.id: c for c in cells}
    level: dict[str, float] = {}
    for c in reversed(cells):  # upstream before downstream, so children are done first
        level[c.id] = _estimate(c) + max((level[d] for d in below[c.id]), default=0.0)
    return [replace(by_id[c.id], priority=level[c.id]) for c in cells]


def build_cells(cfg: DemoConfig) -> list[Cell]:
    """The demo's cells, upstream before downstream, keyed and prioritised."""
    from myocollab.experiments.force_compare import DETERMINISTIC
    from myocollab.force import MODEL_NAMES
    from myocollab.sweep.config import CALIBRATION_SESSION, TEST_SESSION, ParticipantSpec

    g = CellGraph()

    def add(cid: str, kind: str, config: dict[str, Any], upstream: tuple[tuple[str, str], ...] = ()) -> str:
        """``g.add``; the run's rig (timing, limits) goes into every cell's config (absent: the built-in rig)."""
        return g.add(cid, kind, config if cfg.rig is None else {**config, "rig": dict(cfg.rig)}, upstream)

    people = [ParticipantSpec(k, cfg.arm, "workstation") for k in range(1, cfg.participants + 1)]
    add("skill/demos", "skill", {"n_demos": cfg.n_demos, "demo_seed": cfg.seed + 1000})
    for p in people:
        rec = add(f"rec/{p.label}", "recordings", {
            "participant": p.to_dict(), "calibration_s": cfg.train_s, "test_s": cfg.test_s,
            "calibration_session": CALIBRATION_SESSION, "test_session": TEST_SESSION})
        first = p.seed == 1
        models = MODEL_NAMES if first else ("aga-tgnn",)
        for model in models:
            seeds: list[int | None] = [None] if model in DETERMINISTIC else list(
                cfg.force_seed_list if first else cfg.force_seed_list[:1])
            for seed in seeds:
                add(f"force/{p.label}/{model}" + ("" if seed is None else f"/s{seed}"), "force",
                      {"participant": p.to_dict(), "model": model, "seed": seed,
                       "epochs": None if model in DETERMINISTIC else cfg.force_epochs, "hyperparameters": {}},
                      (("recordings", rec),))
    for p in people:
        for path in cfg.force_paths:
            for name in (cfg.rows(path) if p.seed == 1 else cfg.table5_controllers):
                config: dict[str, Any] = {"participant": p.to_dict(), "controller": name, "seed": cfg.seed,
                                          "force_path": path, "budget": cfg.control_budget, "trials": cfg.trials}
                upstream: tuple[tuple[str, str], ...] = (("skill", "skill/demos"),)
                if path == "estimated":
                    config["force_model"] = "aga-tgnn"
                    upstream += (("force_model", f"force/{p.label}/aga-tgnn/s{cfg.seed}"),)
                add(f"ctrl/{p.label}/{name}/{path}/s{cfg.seed}", "controller", config, upstream)
    return _with_priorities(g.cells)


# ---------------------------------------------------------------------------- reading the cells
class _Cells:
    """Committed cell results and file folders, by cell id."""

    def __init__(self, cells: Sequence[Cell], cache: Any) -> None:
        self.by_id = {c.id: c for c in cells}
        self.cache = cache

    def result(self, cid: str) -> dict[str, Any]:
        return dict(self.cache.entry(self.by_id[cid].key)["result"])

    def files(self, cid: str) -> Path:
        return Path(self.cache.dir(self.by_id[cid].key)) / "files"

    def has(self, cid: str) -> bool:
        return cid in self.by_id and bool(self.cache.has(self.by_id[cid].key))


def _rel(path: Path, run_dir: Path) -> str:
    return str(path.relative_to(run_dir))


def _force_table(tid: str, title: str, rows: list[dict[str, Any]], n_seeds: int) -> dict[str, Any]:
    def ms(r: dict[str, Any], key: str) -> str:
        mean = f"{r[f'{key}_mean']:.3f}"
        return f"{mean} ± {r[f'{key}_std']:.3f}" if n_seeds > 1 else mean

    out = []
    for r in rows:
        paper = r.get("paper_mean_error")
        out.append([r["model"], r["axis"], ms(r, "median_error"), ms(r, "mean_error"), ms(r, "max_error"),
                    f"{r['rmse_mean']:.3f}", f"{r['r2_mean']:.3f}",
                    "—" if paper is None else
                    f"{r['paper_median_error']:.3f} / {r['paper_mean_error']:.3f} / {r['paper_max_error']:.3f}"])
    return {"id": tid, "title": title,
            "columns": ["Method", "Direction", "Median error (N)", "Mean error (N)", "Maximum error (N)",
                        "RMSE (N)", "R²", "Paper median / mean / max (N)"],
            "rows": out,
            "note": ("Ours: mean ± std over " + (f"{n_seeds} training seeds" if n_seeds > 1 else "one training seed")
                     + " (FOS and ridge are deterministic: one fit) on the held-out test session; the paper's "
                     "values are from its Tables 2-3 (real participants, so they are a reference, not a target).")}


def _force_section(cfg: DemoConfig, cells: _Cells, run_dir: Path) -> dict[str, Any]:
    """Tables 2-3 (participant 1), the other participants' calibration, Figures 3 and 9-11, A1-A2."""
    from myocollab.config import FeatureConfig
    from myocollab.data.io import read_recording
    from myocollab.experiments.force_compare import (
        DISPLAY_NAMES,
        PAPER_TABLE2,
        PAPER_TABLE3,
        TABLE2_MODELS,
        TABLE3_MODELS,
        _summarise,
        _table_rows,
        _winner,
    )
    from myocollab.force import MODEL_NAMES, load_model
    from myocollab.report.features import plot_feature_figure
    from myocollab.report.force import adjacency_heatmaps, error_boxplots, prediction_curves

    fig_dir = run_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    preds: dict[str, Any] = {}
    first_seed = {m: f"force/p1/{m}" if cells.has(f"force/p1/{m}") else f"force/p1/{m}/s{cfg.seed}"
                  for m in MODEL_NAMES}
    for m in MODEL_NAMES:
        ids = [cid for cid in cells.by_id if cid == f"force/p1/{m}" or cid.startswith(f"force/p1/{m}/s")]
        per_seed = [cells.result(cid)["metrics"] for cid in ids]
        results[m] = {"summary": _summarise(per_seed), "display_name": DISPLAY_NAMES[m]}
        pz = np.load(cells.files(first_seed[m]) / "predictions.npz")
        preds[m] = {"t": pz["t"], "pred": pz["force_pred"], "true": pz["force_true"], "labels": list(per_seed[0])}
    n_seeds = cfg.force_seeds
    t2 = _table_rows([m for m in TABLE2_MODELS if m in results], results, PAPER_TABLE2)
    t3 = _table_rows([m for m in TABLE3_MODELS if m in results], results, PAPER_TABLE3)
    tables = [_force_table("Table 2", "Ablation study of the arm force estimation model (participant 1)", t2, n_seeds),
              _force_table("Table 3", "Performance of the arm force estimation models (participant 1)", t3, n_seeds)]
    for k in range(2, cfg.participants + 1):
        r = cells.result(f"force/p{k}/aga-tgnn/s{cfg.seed}")["metrics"]
        tables.append({"id": f"Calibration, participant {k}",
                       "title": f"AGA-TGNN calibrated for participant {k} on its own session (seed {cfg.seed}), "
                                "on its held-out test session",
                       "columns": ["Direction", "Median error (N)", "Mean error (N)", "Maximum error (N)", "R²"],
                       "rows": [[a, f"{v['median_error']:.3f}", f"{v['mean_error']:.3f}", f"{v['max_error']:.3f}",
                                 f"{v['r2']:.3f}"] for a, v in r.items()]})
    figures = []
    rec_dir = cells.files("rec/p1")
    calib = read_recording(rec_dir / "calibration.npz")
    test = read_recording(rec_dir / "test.npz")
    seconds = min(20.0, calib.duration_s)
    plot_feature_figure(calib, FeatureConfig(), fig_dir / "figure3_features.png", seconds=seconds)
    figures.append({"id": "Figure 3", "title": f"Raw EMG, moving RMS (Eq. 1) and low-passed amplitude (Eq. 2) per "
                    f"channel, first {seconds:.0f} s of participant 1's calibration session.",
                    "path": _rel(fig_dir / "figure3_features.png", run_dir)})
    for fname, fid, title, names in (
        ("fig9_ablation_curves.png", "Figure 9", "Estimated vs measured force per axis: AGA-TGNN and its ablations "
         "(literal Eq. 8, fixed adjacency, LSTM-only).", TABLE2_MODELS),
        ("fig10_baseline_curves.png", "Figure 10", "Estimated vs measured force per axis: AGA-TGNN, FOS, LSTM, "
         "Deep-LSTM and ridge.", TABLE3_MODELS),
    ):
        prediction_curves({n: preds[n] for n in names if n in preds}, fig_dir / fname, display=DISPLAY_NAMES)
        figures.append({"id": fid, "title": title + f" Participant 1's test session, seed {cfg.seed}.",
                        "path": _rel(fig_dir / fname, run_dir)})
    error_boxplots(preds, fig_dir / "fig11_error_boxplots.png", display=DISPLAY_NAMES)
    figures.append({"id": "Figure 11", "title": "Absolute error distributions per model and axis.",
                    "path": _rel(fig_dir / "fig11_error_boxplots.png", run_dir)})
    for i, m in enumerate(("aga-tgnn", "fixed-tgnn")):
        est = load_model(cells.files(first_seed[m]) / "model")
        if est.spec_.n_angles:
            path = fig_dir / f"adjacency_{m}.png"
            adjacency_heatmaps(est, test, path, title=DISPLAY_NAMES[m])
            figures.append({"id": f"Figure A{i + 1}", "title": (
                "Learned angle-guided adjacency A(θ) (Eq. 6-7) at several postures of the test session."
                if m == "aga-tgnn" else "The fixed-adjacency TGNN's single learned A."), "path": _rel(path, run_dir)})
    win = _winner(results)
    mae = win["mean_abs_error_n"]
    headline: dict[str, Any] = {"force: best model by mean abs. error (participant 1)": DISPLAY_NAMES.get(
        str(win["by_mean_abs_error"]), str(win["by_mean_abs_error"]))}
    for m in ("aga-tgnn", "deep-lstm", "lstm", "fos"):
        if m in mae:
            headline[f"force: {DISPLAY_NAMES[m]} mean abs. error (N, mean of axes)"] = round(float(mae[m]), 4)
    return {"title": "Force estimation (Tables 2-3)", "tables": tables, "figures": figures, "headline": headline,
            "text": "Each model is calibrated on participant 1's workstation calibration session (chronological "
                    "train/validation split, early stopping, the same epoch budget for every neural model) and "
                    "tested on a separate session. Errors are absolute errors in N per axis at the 100 Hz "
                    "model rate; every cell is one training run."}


def _skill_section(cells: _Cells, run_dir: Path) -> dict[str, Any]:
    from myocollab.data.demos import read_demos
    from myocollab.report.assembly import plot_demo_phases

    res = cells.result("skill/demos")
    crit = res["criteria"]
    demos = read_demos(cells.files("skill/demos") / "demos.h5")
    fig = run_dir / "figures" / "figure6_demo.png"
    fig.parent.mkdir(parents=True, exist_ok=True)
    plot_demo_phases(demos[0], fig, axis=1)
    def g(vals: Sequence[float]) -> list[str]:
        return [f"{float(v):.4g}" for v in vals]

    rows = [
        ["F_imt (N), Eq. 11", *g([*crit["f_imt_n"], crit["f_imt_overall_n"]])],
        ["V_imt (m/s change per cycle), Eq. 14", *g([*crit["v_imt_m_s"], crit["v_imt_overall_m_s"]])],
        ["P_imt (N change per cycle), Eq. 14", *g([*crit["p_imt_n"], crit["p_imt_overall_n"]])],
    ]
    return {"title": "Demonstrations and skill criteria",
            "text": "Simulated leader-follower demonstrations (the follower blindfolded: it moves only in response "
                    "to the leader's force) give the skill criteria. They are computed once, here, and every "
                    "controller of this report is trained and scored with exactly these criteria.",
            "tables": [{"id": "Skill criteria", "title": f"Skill criteria from {res['n_demos']} simulated "
                        f"leader-follower demonstrations (seed {res['demo_seed']}; {res['successes']} succeeded)",
                        "columns": ["Criterion", "x", "y", "z", "overall"], "rows": rows}],
            "figures": [{"id": "Figure 6", "title": "Force and speed along Y in a simulated leader-follower "
                         "demonstration, with the leader's four sub-motions (Accel, RT, Decel, FA) shaded.",
                         "path": _rel(fig, run_dir)}],
            "headline": {}}


def _compare_result(cfg: DemoConfig, cells: _Cells, path: str) -> dict[str, Any]:
    """The cells of one force path in the layout of ``assembly_compare.json`` (for its table functions)."""
    parts: dict[str, Any] = {}
    for k in range(1, cfg.participants + 1):
        names = cfg.rows(path) if k == 1 else cfg.table5_controllers
        ctl = {}
        label = _PATH_LABEL[path]
        for n in names:
            r = cells.result(f"ctrl/p{k}/{n}/{path}/s{cfg.seed}")
            ctl[n] = {"summary": r["summary"], "training": r["training"]}
            label = r["force_path_label"]
        parts[str(k)] = {"participant_seed": k, "force_path": label, "controllers": ctl}
    return {"protocol": {"trials": cfg.trials, "budget": cfg.control_budget, "seed": cfg.seed,
                         "controllers": list(cfg.rows(path)), "table5_controllers": list(cfg.table5_controllers)},
            "participants": parts}


def _table4(result: dict[str, Any], path: str, cfg: DemoConfig) -> dict[str, Any]:
    from myocollab.experiments.assembly_tables import table4_rows

    cols, rows = table4_rows(result)
    head = "estimated force" if path == "estimated" else "true force"
    return {"id": f"Table 4 ({head})",
            "title": f"Performance of the control models on the {_PATH_LABEL[path]}: {cfg.trials} seeded trials "
                     f"each, participant 1, training budget '{cfg.control_budget}', seed {cfg.seed}",
            "columns": cols, "rows": rows,
            "note": "Ours: mean ± std [95 % CI of the mean]; the paper's value in parentheses. Time and error are "
                    "over successful trials. Each controller is trained and evaluated on this force path. "
                    "'proposed' is the imitation actor-critic with fuzzy replay and our documented deviations, "
                    "'proposed (paper-literal)' the same learner as Eq. 19-27 write it, 'ablation' one replay "
                    "buffer. docs/control.md lists every deviation with its measured effect."}


def _coverage(cells: _Cells, k: int, run_dir: Path, cfg: DemoConfig) -> tuple[list[Any], dict[str, Any] | None]:
    """Participant ``k``'s coverage row, and (participant 1) the coverage figure."""
    cov = cells.result(f"rec/p{k}")["coverage"]
    ang = cov["angles"]
    outside = None if ang is None else float(ang["outside_any"])
    nearest = cov.get("nearest_posture_deg") or {}
    row = [f"{k} (seed {k})", f"{cfg.train_s:.0f} s workstation",
           "n/a" if outside is None else f"{100 * outside:.1f} %",
           "n/a" if not nearest else f"{nearest['median']:.2f} / {nearest['p95']:.2f} / {nearest['max']:.2f}"]
    if k != 1:
        return row, None
    from myocollab.data.coverage import plot_coverage, posture_coverage
    from myocollab.data.io import read_recording
    from myocollab.sim.participant import Participant

    calib = read_recording(cells.files("rec/p1") / "calibration.npz")
    task, names = Participant(1, arm=cfg.arm).task_postures()
    assert calib.angles is not None
    rep = posture_coverage(calib.angles, task, names)
    path = run_dir / "figures" / "coverage_p1.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    plot_coverage(rep, path, calib.angles, task, title="participant 1: calibration vs the task's postures")
    return row, {"id": "Figure C1", "title": "Calibration coverage of the task (participant 1): per-angle range of "
                 "the calibration session (5-95 %) against the postures of the task's workspace (inverse "
                 "kinematics over the task box), and the postures of both (myocollab data coverage).",
                 "path": _rel(path, run_dir)}


def _control_sections(cfg: DemoConfig, cells: _Cells, run_dir: Path) -> list[dict[str, Any]]:
    from myocollab.experiments.assembly_tables import table5_rows
    from myocollab.report.control import plot_figure13, plot_reward_curves

    results = {path: _compare_result(cfg, cells, path) for path in cfg.force_paths}
    est_tables = []
    for path in cfg.force_paths:  # estimated first: the headline
        est_tables.append(_table4(results[path], path, cfg))
    if cfg.participants > 1:
        rows5: list[list[str]] = []
        cols5: list[str] = []
        for path in cfg.force_paths:
            cols5, r = table5_rows(results[path])
            rows5 += r
        est_tables.append({"id": "Table 5", "title": "Per simulated participant, on each force path (the estimated "
                           "path uses each participant's own calibration)", "columns": cols5, "rows": rows5})
    cov_rows = []
    figures = []
    for k in range(1, cfg.participants + 1):
        row, fig = _coverage(cells, k, run_dir, cfg)
        cov_rows.append(row)
        if fig:
            figures.append(fig)
    warnings = [f"participant {k}: {w}" for k in range(1, cfg.participants + 1)
                if (w := cells.result(f"rec/p{k}").get("coverage_warning"))]
    est_tables.append({"id": "Calibration coverage", "title": "Postures of the task outside each participant's "
                       "calibrated range", "columns": ["Participant", "calibration", "task postures outside on >= 1 "
                       "angle", "nearest calibration posture, median / p95 / max (deg)"], "rows": cov_rows,
                       "note": ("Target: the postures of the task's workspace (inverse kinematics over the task box, "
                                "as `myocollab data coverage CALIB --task-participant K`). "
                                + (" ".join(f"Warning, {w}" for w in warnings) if warnings else
                                   "No calibration leaves more than 20 % of the task's postures uncovered."))})
    headline: dict[str, Any] = {}
    for path in cfg.force_paths:
        p1 = results[path]["participants"]["1"]["controllers"]
        for n in ("proposed", "ADC", "GPRIL"):
            if n in p1:
                s = p1[n]["summary"]
                headline[f"assembly ({path} force): {n} success rate"] = (
                    f"{s['n_success']}/{s['n_trials']} ({100 * (s['success_rate']['mean'] or 0):.0f}%)")
    section1 = {"title": "EMG in the loop: the controllers on the estimated force (Tables 4-5)",
                "text": "The paper's point is EMG as the interface: the robot follows the force estimated from the "
                        "operator's muscles. Here each participant's AGA-TGNN, calibrated on a workstation session, "
                        "estimates the force from the simulated EMG and joint angles in the loop; each controller "
                        "is trained and evaluated on it, on the same seeded trials as on the true force (the "
                        "second table). The coverage figure shows how much of the task's postures the calibration "
                        "session covered.",
                "tables": est_tables, "figures": figures, "headline": headline}
    # Figures 12-13 from the true-force path (the paper's), else the estimated one
    path = "true" if "true" in cfg.force_paths else cfg.force_paths[0]
    figs = []
    fig_dir = run_dir / "figures"
    if "proposed" in cfg.rows(path):
        curves = cells.result(f"ctrl/p1/proposed/{path}/s{cfg.seed}")["training"].get("curves")
        if curves:
            f12 = plot_reward_curves(curves, fig_dir / "figure12.png")
            figs.append({"id": "Figure 12", "title": "Reward per iteration in pre-training (a) and per episode in "
                         f"task training (b) of the proposed controller ({path} force); the demonstration's reward "
                         "level (2) is marked.", "path": _rel(Path(f12), run_dir)})
    traces = {n: json.loads((cells.files(f"ctrl/p1/{n}/{path}/s{cfg.seed}") / "trace.json").read_text())
              for n in cfg.rows(path)}
    plot_figure13({"figure13_traces": traces}, fig_dir / "figure13.png")
    figs.append({"id": "Figure 13", "title": f"Operator force and robot speed over the first trial, per controller "
                 f"({path} force).", "path": _rel(fig_dir / "figure13.png", run_dir)})
    section2 = {"title": "Controller training and trials (Figures 12-13)",
                "text": "Every controller runs through the same seeded assembly trials with the same simulated "
                        "operator.", "tables": [], "figures": figs, "headline": {}}
    return [section1, section2]


# ---------------------------------------------------------------------------- the run
@dataclass
class DemoRun:
    """What :func:`run_demo` produced."""

    report: Path
    summary: dict[str, Any]
    run: dict[str, Any]
    failed: dict[str, str]


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "n/a"


def run_demo(
    cfg: DemoConfig,
    out_dir: Path,
    executor: Any = None,
    *,
    force: bool = False,
    command: str = "myocollab demo",
    on_update: Callable[[Any], None] | None = None,
) -> DemoRun:
    """Run (or resume) the demo into ``out_dir`` and write ``report.html``, ``summary.json``, ``run.json``.

    Parameters
    ----------
    cfg : DemoConfig
    out_dir : Path
        Output folder; the cell cache is ``out_dir/cache``.
    executor : Executor, optional
        Default: a local process pool with one worker per available core.
    force : bool
        Drop the cache first and redo every cell.
    command : str
        Shown in the report.
    on_update : callable, optional
        Progress: called with the live :class:`~myocollab.sweep.runner.SweepState`.

    Returns
    -------
    DemoRun
        When a cell failed, ``failed`` names it and no report is written (a re-run retries it).
    """
    import time

    from myocollab.report.html import build_report
    from myocollab.sweep.cache import CellCache
    from myocollab.sweep.executors import LocalExecutor
    from myocollab.sweep.runner import STATES, run_cells

    t0 = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    if force and (out_dir / "cache").exists():
        shutil.rmtree(out_dir / "cache")
    engine = executor if executor is not None else LocalExecutor()
    cells = build_cells(cfg)
    cache = CellCache(out_dir / "cache")
    load_before = _load()
    run = run_cells(cells, cache, engine, on_update=on_update)
    cells_s = time.perf_counter() - t0
    by_kind: dict[str, float] = {}
    cpu_by_kind: dict[str, float] = {}
    for st in run.state.cells.values():
        if st.status == "done" and st.seconds is not None:
            kind = st.cell.kind if st.cell.kind != "controller" else f"controller ({st.cell.config['force_path']})"
            by_kind[kind] = by_kind.get(kind, 0.0) + float(st.seconds)
            cpu = cache.entry(st.cell.key).get("timing", {}).get("cpu_seconds")
            if cpu is not None:
                cpu_by_kind[kind] = cpu_by_kind.get(kind, 0.0) + float(cpu)
    run_doc: dict[str, Any] = {
        **run.described, "command": command, "cells_wall_seconds": cells_s, "load_before": load_before,
        "load_after_cells": _load(), "cpu_count": os.cpu_count(),
        "counts": {s: run.state.count(s) for s in STATES if run.state.count(s)}, "retries": run.retries,
        "cell_seconds_by_kind": by_kind, "cell_cpu_seconds_by_kind": cpu_by_kind,
        "cells": {cid: {"status": st.status, "seconds": st.seconds, "error": st.error, "key": st.cell.key,
                        "cpu_seconds": cache.entry(st.cell.key).get("timing", {}).get("cpu_seconds")
                        if st.status == "done" else None}
                  for cid, st in run.state.cells.items()},
    }
    if run.failed:
        write_json_atomic(out_dir / "run.json", run_doc, sort_keys=False)
        return DemoRun(out_dir / "report.html", {}, run_doc, run.failed)
    view = _Cells(cells, cache)
    sections = [*_control_sections(cfg, view, out_dir)]
    sections.insert(1, _force_section(cfg, view, out_dir))
    sections.insert(2, _skill_section(view, out_dir))
    headline: dict[str, Any] = {}
    for s in sections:
        headline.update(s.pop("headline", {}))
    flat_cfg = cfg.to_dict()
    run_doc["wall_seconds"] = time.perf_counter() - t0
    run_doc["load_after"] = _load()
    timings = [(f"{kind} cells (sum of cell times)", sec, False) for kind, sec in sorted(by_kind.items())]
    timings.append((f"whole run, wall ({run.described.get('executor', '?')}, "
                    f"workers {run.described.get('workers', run.described.get('cluster_cpus', '?'))}; load "
                    f"{load_before} before)", float(run_doc["wall_seconds"]), run.state.count("cached") == len(cells)))
    report = build_report(out_dir, sections, title="myocollab demo: the whole method on simulated participants",
                          command=command, config={**flat_cfg, "executor": run.described.get("executor"),
                                                   "workers": run.described.get("workers")},
                          timings=timings, headline=headline)
    summary = {"headline": headline, "config": flat_cfg,
               "tables": [t for s in sections for t in s["tables"]],
               "cells": {c.id: c.key for c in cells}}
    write_json_atomic(out_dir / "summary.json", summary)
    write_json_atomic(out_dir / "run.json", run_doc, sort_keys=False)
    return DemoRun(report, summary, run_doc, {})


def load_summary(out_dir: Path) -> dict[str, Any]:
    """The ``summary.json`` of a finished run."""
    return dict(json.loads((out_dir / "summary.json").read_text()))


def cell_counts(cfg: DemoConfig) -> Mapping[str, int]:
    """How many cells of each kind the demo runs (for the CLI's plan line)."""
    out: dict[str, int] = {}
    for c in build_cells(cfg):
        out[c.kind] = out.get(c.kind, 0) + 1
    return out

"""``myocollab demo``: the paper's whole protocol on simulated participants, as one report.

Stages (each cached and resumable, see :mod:`myocollab.experiments.stages`):

1. ``recordings`` — simulate each participant's calibration session (free guiding, section 2.1.1)
   and a separate test session; Figure 3 (raw EMG, RMS, low-passed amplitude).
2. ``force`` — calibrate and compare the six force models per participant (Tables 2-3,
   Figures 9-11, learned A(theta) heatmaps).
3. ``skill`` — simulate leader-follower demonstrations and extract the skill criteria
   (Eq. 11-16); Figure 6.
4. ``control`` — train the imitation actor-critic (both phases, Figure 12) and the baselines,
   and compare them on the assembly task (Tables 4-5, Figure 13).
5. the HTML report, from the stages' manifests only.

This module only wires the stages; the algorithms live in their packages.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.experiments.stages import Stage, StageResult, run_stages, write_json_atomic


@dataclass(frozen=True)
class DemoConfig:
    """Budget and seeds of one demo run.

    Attributes
    ----------
    quick : bool
        The CI-sized protocol (one participant, short sessions, one seed, few trials).
    seed : int
        Master seed; participant ``k`` is ``seed + k``, sessions and trials derive from it.
    participants : int
        Simulated participants (the paper's Table 5 has two).
    train_s, test_s : float
        Calibration and test session lengths per participant, s.
    force_seeds : int
        Training seeds per force model (mean +- std in Tables 2-3).
    force_epochs : int
        Epoch cap per force model (early stopping may end sooner).
    force_max_train_s : float or None
        Optional wall-clock cap per neural training run, s. Default None: the epoch budget alone
        (``force_epochs`` with early stopping), the same for every model, so results do not
        depend on machine load (a cap penalises the slowest model).
    n_demos : int
        Leader-follower demonstrations for the skill criteria.
    trials : int
        Assembly trials per controller (Table 4).
    control_budget : str
        Training budget of the learned controllers, a key of
        ``experiments.assembly_compare.BUDGETS`` (``"smoke"``, ``"quick"`` or ``"full"``).
    arm : str
        Participant arm backend (``"light"`` or ``"myoarm"``).
    force_path : str
        What the controllers are trained and compared on: ``"true"`` (true operator force plus
        sensor noise, the default) or ``"estimated"`` (each participant's calibrated AGA-TGNN on
        the simulated EMG, as on a real system).
    estimated_trials : int
        Trials of the closed-loop check on the estimated-force path (participant 1's
        calibrated AGA-TGNN in the loop) for the reference follower and ADC; 0 skips it.
    controllers : tuple of str
        Table 4 rows (names of ``myocollab.control.registry.CONTROLLERS``); the quick protocol
        keeps the paper's four (GPRIL, ADC, proposed, ablation) to stay within its budget.
    """

    quick: bool = False
    seed: int = 0
    participants: int = 2
    train_s: float = 300.0
    test_s: float = 120.0
    force_seeds: int = 3
    force_epochs: int = 30
    force_max_train_s: float | None = None
    n_demos: int = 10
    trials: int = 30
    control_budget: str = "quick"
    arm: str = "light"
    force_path: str = "true"
    estimated_trials: int = 5
    controllers: tuple[str, ...] = ("GPRIL", "ADC", "proposed", "proposed-literal", "ablation", "no-bc", "SAC", "bc-only")

    def __post_init__(self) -> None:
        from myocollab.control.registry import CONTROLLER_ORDER

        unknown = [c for c in self.controllers if c not in CONTROLLER_ORDER]
        if unknown or not self.controllers:
            raise ValueError(f"DemoConfig.controllers: unknown or empty {unknown or list(self.controllers)}; "
                             f"choose from {list(CONTROLLER_ORDER)}")
        if self.participants < 1:
            raise ValueError(f"DemoConfig.participants must be >= 1, got {self.participants}")
        if self.train_s <= 0 or self.test_s <= 0:
            raise ValueError("DemoConfig.train_s and test_s must be > 0")
        if self.force_seeds < 1 or self.trials < 1 or self.n_demos < 1:
            raise ValueError("DemoConfig.force_seeds, trials and n_demos must be >= 1")
        if self.force_path not in ("estimated", "true"):
            raise ValueError(f"DemoConfig.force_path must be 'estimated' or 'true', got {self.force_path!r}")
        if self.control_budget not in ("smoke", "quick", "full"):
            raise ValueError(
                f"DemoConfig.control_budget must be 'smoke', 'quick' or 'full', got {self.control_budget!r}"
            )

    @classmethod
    def quick_config(cls, seed: int = 0, arm: str = "light") -> DemoConfig:
        """The <= 3-minute protocol that CI runs."""
        return cls(quick=True, seed=seed, participants=1, train_s=60.0, test_s=30.0, force_seeds=1,
                   force_epochs=4, n_demos=3, trials=4, control_budget="smoke",
                   arm=arm, estimated_trials=1, controllers=("GPRIL", "ADC", "proposed", "ablation"))


# ---------------------------------------------------------------------------- stages
def _participant_seeds(cfg: dict[str, Any]) -> list[int]:
    # Participants 1..P, as in the assembly comparison (its Table 5 rows are participants 1 and 2).
    return [1 + k for k in range(int(cfg["participants"]))]


def stage_recordings(stage_dir: Path, cfg: dict[str, Any], upstream: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Simulate calibration and test sessions per participant; Figure 3."""
    from myocollab.data.io import write_recording
    from myocollab.sim.participant import Participant

    files: dict[str, dict[str, str]] = {}
    figures: list[dict[str, Any]] = []
    for pseed in _participant_seeds(cfg):
        person = Participant(pseed, arm=cfg["arm"])
        train = person.simulate_session(cfg["train_s"], session_seed=1)
        test = person.simulate_session(cfg["test_s"], session_seed=2)
        entry = {}
        for name, rec in (("train", train), ("test", test)):
            path = stage_dir / f"participant{pseed}_{name}.h5"
            write_recording(rec, path)
            entry[name] = str(path.relative_to(stage_dir.parent))
        files[str(pseed)] = entry
        if not figures:
            from myocollab.report.features import plot_feature_figure

            fig_path = stage_dir / "figure3_features.png"
            seconds = min(20.0, train.duration_s)
            plot_feature_figure(train, FeatureConfig(), fig_path, seconds=seconds)
            figures.append({"id": "Figure 3", "title": f"Raw EMG, moving RMS (Eq. 1) and low-passed amplitude "
                            f"(Eq. 2) per channel, first {seconds:.0f} s of participant {pseed}'s "
                            "calibration session.", "path": str(fig_path.relative_to(stage_dir.parent))})
    return {"files": files, "figures": figures, "tables": []}


def stage_skill(stage_dir: Path, cfg: dict[str, Any], upstream: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Leader-follower demonstrations and the skill criteria (Eq. 11-16); Figure 6."""
    from myocollab.data.demos import write_demos
    from myocollab.report.assembly import plot_demo_phases
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    demos = simulate_demos(int(cfg["n_demos"]), seed=int(cfg["seed"]) + 1000)
    write_demos(demos, stage_dir / "demos.h5")
    dt = float(np.median(np.diff(demos[0].t)))
    criteria = extract_skill(demos, dt)
    crit = criteria.to_dict()
    write_json_atomic(stage_dir / "criteria.json", crit)
    fig = stage_dir / "figure6_demo.png"
    plot_demo_phases(demos[0], fig, axis=1)
    axes = ("x", "y", "z")
    rows = [
        ["F_imt (N), Eq. 11", *crit["f_imt_n"], crit["f_imt_overall_n"]],
        ["V_imt (m/s change per cycle), Eq. 14", *crit["v_imt_m_s"], crit["v_imt_overall_m_s"]],
        ["P_imt (N change per cycle), Eq. 14", *crit["p_imt_n"], crit["p_imt_overall_n"]],
    ]
    successes = sum(bool(d.meta.get("success")) for d in demos)
    return {
        "tables": [{"id": "Skill criteria", "title": f"Skill criteria from {len(demos)} simulated leader-follower "
                    f"demonstrations ({successes} succeeded)", "columns": ["Criterion", *axes, "overall"],
                    "rows": rows}],
        "figures": [{"id": "Figure 6", "title": "Force and speed along Y in a simulated leader-follower "
                     "demonstration, with the leader's four sub-motions (Accel, RT, Decel, FA) shaded.",
                     "path": str(fig.relative_to(stage_dir.parent))}],
        "criteria": crit,
        "demos_file": str((stage_dir / "demos.h5").relative_to(stage_dir.parent)),
    }


def _load_pair(run_dir: Path, files: dict[str, str]) -> tuple[Any, Any]:
    from myocollab.data.io import read_recording

    return read_recording(run_dir / files["train"]), read_recording(run_dir / files["test"])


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
                     + " (FOS is deterministic: one fit) on the held-out test session; the paper's values are "
                     "from its Tables 2-3 (real participants, so they are a reference, not a target).")}


def stage_force(stage_dir: Path, cfg: dict[str, Any], upstream: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Calibrate and compare the force models per participant (Tables 2-3, Figures 9-11)."""
    from myocollab.experiments.force_compare import run_force_compare

    run_dir = stage_dir.parent
    seeds = [int(cfg["seed"]) + i for i in range(int(cfg["force_seeds"]))]
    participants = upstream["recordings"]["files"]
    tables: list[dict[str, Any]] = []
    figures: list[dict[str, Any]] = []
    models: dict[str, str] = {}
    headline: dict[str, Any] = {}
    for k, (pseed, files) in enumerate(participants.items()):
        train, test = _load_pair(run_dir, files)
        pdir = stage_dir / f"participant{pseed}"
        first = k == 0
        result = run_force_compare(train, test, pdir, seeds=seeds if first else seeds[:1],
                                   models=None if first else ["aga-tgnn"],  # type: ignore[arg-type]
                                   epochs=int(cfg["force_epochs"]), max_train_s=None if cfg["force_max_train_s"] is None else float(cfg["force_max_train_s"]),
                                   progress=True, figures=first,
                                   label=f"simulated participant {pseed}")
        models[pseed] = str((pdir / "models" / "aga-tgnn").relative_to(run_dir))
        if first:
            tables.append(_force_table("Table 2", "Ablation study of the arm force estimation model "
                                       f"(participant {pseed})", result["tables"]["table2"], len(seeds)))
            tables.append(_force_table("Table 3", "Performance of the arm force estimation models "
                                       f"(participant {pseed})", result["tables"]["table3"], len(seeds)))
            titles = {
                "fig9_ablation_curves.png": ("Figure 9", "Estimated vs measured force per axis: AGA-TGNN and its "
                                             "ablations (fixed adjacency, LSTM-only)."),
                "fig10_baseline_curves.png": ("Figure 10", "Estimated vs measured force per axis: AGA-TGNN, FOS, "
                                              "LSTM and Deep-LSTM."),
                "fig11_error_boxplots.png": ("Figure 11", "Absolute error distributions per model and axis."),
                "adjacency_aga-tgnn.png": ("Figure A1", "Learned angle-guided adjacency A(θ) (Eq. 6-7) at "
                                           "several postures of the test session."),
                "adjacency_fixed-tgnn.png": ("Figure A2", "The fixed-adjacency TGNN's single learned A."),
            }
            for fname in result["figures"]:
                fid, ftitle = titles.get(fname, (fname, fname))
                figures.append({"id": fid, "title": ftitle, "path": str((pdir / fname).relative_to(run_dir))})
            mae = result["winner"]["mean_abs_error_n"]
            headline["force: best model by mean abs. error"] = result["winner"]["by_mean_abs_error"]
            if "aga-tgnn" in mae:
                headline["force: AGA-TGNN mean abs. error (N, mean of axes)"] = float(mae["aga-tgnn"])
            if "deep-lstm" in mae:
                headline["force: Deep-LSTM mean abs. error (N, mean of axes)"] = float(mae["deep-lstm"])
        else:
            s = result["models"]["aga-tgnn"]["summary"]
            tables.append({"id": f"Calibration, participant {pseed}",
                           "title": f"AGA-TGNN calibrated for participant {pseed} (one seed)",
                           "columns": ["Direction", "Median error (N)", "Mean error (N)", "Maximum error (N)", "R²"],
                           "rows": [[a, s[a]["median_error"]["mean"], s[a]["mean_error"]["mean"],
                                     s[a]["max_error"]["mean"], s[a]["r2"]["mean"]] for a in s]})
    return {"tables": tables, "figures": figures, "models": models, "headline": headline}


def stage_control(stage_dir: Path, cfg: dict[str, Any], upstream: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Train the controllers and compare them on the assembly task (Tables 4-5, Figures 12-13).

    Then, when ``estimated_trials > 0``, the closed-loop check: the reference human-like follower
    and ADC on the estimated-force path, with participant 1's calibrated AGA-TGNN in the loop.
    """
    from myocollab.experiments.assembly_compare import run_assembly_compare
    from myocollab.force.streaming import streaming_factory

    run_dir = stage_dir.parent
    model_dirs = [run_dir / m for m in upstream["force"]["models"].values()]

    factories = [streaming_factory(p) for p in model_dirs] if cfg["force_path"] == "estimated" else None
    result = run_assembly_compare(stage_dir, trials=int(cfg["trials"]), participants=int(cfg["participants"]),
                                  budget=str(cfg["control_budget"]), seed=int(cfg["seed"]),
                                  include=list(cfg["controllers"]), force_source_factories=factories)
    manifest = _control_manifest(stage_dir, result)
    if int(cfg["estimated_trials"]) > 0 and cfg["force_path"] == "true":
        manifest["tables"].append(_estimated_path_check(stage_dir, streaming_factory(model_dirs[0]),
                                                        int(cfg["estimated_trials"])))
    return manifest


def _estimated_path_check(stage_dir: Path, force_source_factory: Callable[[], Any], trials: int) -> dict[str, Any]:
    """Reference controllers with the EMG force estimate in the loop (participant 1)."""
    from myocollab.control.baselines import AdaptiveAdmittanceController
    from myocollab.experiments.assembly_compare import evaluate_controller, prepare_participant, summarise
    from myocollab.sim.assembly.follower import HumanFollower

    setup = prepare_participant(participant_seed=1, force_source_factory=force_source_factory)
    rows = []
    records: dict[str, Any] = {}
    for name, ctrl in (("human-like follower", HumanFollower()),
                       ("ADC", AdaptiveAdmittanceController.from_demonstrations(setup.samples))):
        res, _ = evaluate_controller(name, ctrl, setup.env_factory, setup.criteria, trials)
        s = summarise(res)
        records[name] = [r.__dict__ for r in res]
        stops = sum(r.safety_stop for r in res)
        rows.append([name, f"{s['n_success']}/{s['n_trials']}", stops,
                     "n/a" if s["comfort"]["mean"] is None else f"{s['comfort']['mean']:.2f}",
                     "n/a" if s["error_mm"]["mean"] is None else f"{s['error_mm']['mean']:.2f}"])
    write_json_atomic(stage_dir / "estimated_path_check.json", records)
    return {"id": "Table 4b", "title": f"Closed loop on the estimated-force path: participant 1's calibrated "
            f"AGA-TGNN in the loop ({trials} trials each)",
            "columns": ["Controller", "Successes", "Safety stops", "Comfort (Eq. 13)", "Error (mm)"],
            "rows": rows,
            "note": "The same trials with the true force succeed for both controllers (Table 4 for ADC; "
                    "docs/assembly.md for the follower). Here the controller sees the force the calibrated "
                    "model estimates from the simulated EMG and joint angles, as on a real system."}


def _control_manifest(stage_dir: Path, result: dict[str, Any]) -> dict[str, Any]:
    from myocollab.experiments.assembly_compare import table4_rows, table5_rows
    from myocollab.report.control import plot_reward_curves

    run_dir = stage_dir.parent
    p1 = result["participants"]["1"]
    cols4, rows4 = table4_rows(result)
    tables = [{"id": "Table 4", "title": f"Performance of the control models ({result['protocol']['trials']} "
               f"trials each, participant 1, force path: {p1['force_path']}, training budget "
               f"'{result['protocol']['budget']}')",
               "columns": cols4, "rows": rows4,
               "note": "Ours: mean ± std [95 % CI of the mean]; the paper's value in parentheses. Time and "
                       "error are over successful trials. 'proposed' is the imitation actor-critic with fuzzy "
                       "replay and our documented deviations, 'proposed (paper-literal)' the same learner as "
                       "Eq. 19-27 write it, 'ablation' one replay buffer, 'no behaviour cloning' without the "
                       "behaviour-cloning start. docs/control.md lists every deviation with its measured effect."}]
    cols5, rows5 = table5_rows(result)
    if rows5:
        tables.append({"id": "Table 5", "title": "The proposed model per simulated participant",
                       "columns": cols5, "rows": rows5})
    figures: list[dict[str, Any]] = []
    curves = p1["controllers"].get("proposed", {}).get("training", {}).get("curves")
    if curves:
        fig12 = plot_reward_curves(curves, stage_dir / "figure12.png")
        figures.append({"id": "Figure 12", "title": "Reward per iteration in pre-training (a) and per episode in "
                        "task training (b) of the proposed controller; the demonstration's reward level (2) "
                        "is marked.", "path": str(fig12.relative_to(run_dir))})
    if result.get("figure13"):
        figures.append({"id": "Figure 13", "title": "Operator force and robot speed over the first trial, per "
                        "controller.", "path": str(Path(result["figure13"]).relative_to(run_dir))})
    headline: dict[str, Any] = {}
    for n in ("proposed", "ADC", "GPRIL"):
        if n in p1["controllers"]:
            s = p1["controllers"][n]["summary"]
            headline[f"assembly: {n} success rate"] = f"{100 * (s['success_rate']['mean'] or 0):.0f}%"
            if s["comfort"]["mean"] is not None:
                headline[f"assembly: {n} comfort (Eq. 13)"] = float(s["comfort"]["mean"])
    return {"tables": tables, "figures": figures, "headline": headline}


# ---------------------------------------------------------------------------- the run
def build_stages(cfg: DemoConfig) -> list[Stage]:
    """The demo's stages with their cache-relevant configuration."""
    base = asdict(cfg)
    rec_cfg = {k: base[k] for k in ("seed", "participants", "train_s", "test_s", "arm")}
    force_cfg = {k: base[k] for k in ("seed", "participants", "force_seeds", "force_epochs", "force_max_train_s",
                                      "quick")}
    skill_cfg = {k: base[k] for k in ("seed", "n_demos")}
    control_cfg = {k: base[k] for k in ("seed", "participants", "trials", "control_budget", "quick", "arm",
                                        "force_path", "estimated_trials", "controllers")}
    return [
        Stage("recordings", "Simulated recordings", stage_recordings, rec_cfg),
        Stage("force", "Force estimation (Tables 2-3)", stage_force, force_cfg, ("recordings",)),
        Stage("skill", "Demonstrations and skill criteria", stage_skill, skill_cfg),
        Stage("control", "Controllers on the assembly task (Tables 4-5)", stage_control, control_cfg,
              ("recordings", "force", "skill")),
    ]


_SECTION_TEXT = {
    "recordings": "Each simulated participant performs the free-guiding calibration protocol of section 2.1.1 "
                  "(6 EMG channels at 1 kHz, elbow and shoulder angles, 3-D hand force) and a separate test "
                  "session on another day (another session seed).",
    "force": "Each model is calibrated on the participant's calibration session (chronological train/validation "
             "split, early stopping) and tested on the separate test session. Errors are absolute errors in N "
             "per axis at the 100 Hz model rate.",
    "skill": "Simulated leader-follower demonstrations (the follower blindfolded: it moves only in response to "
             "the leader's force) give the skill criteria that the expert reward compares against.",
    "control": "Every controller runs through the same seeded assembly trials with the same simulated operator.",
}


def run_demo(
    cfg: DemoConfig,
    out_dir: Path,
    *,
    force: bool = False,
    command: str = "myocollab demo",
    on_start: Callable[[Stage, bool], None] | None = None,
    on_done: Callable[[StageResult], None] | None = None,
) -> tuple[Path, list[StageResult]]:
    """Run (or resume) the demo into ``out_dir`` and write ``out_dir/report.html``.

    Returns
    -------
    (Path, list of StageResult)
        The report path and the per-stage results.
    """
    from myocollab.report.html import build_report

    results = run_stages(build_stages(cfg), out_dir, force=force, on_start=on_start, on_done=on_done)
    sections = [{"title": r.title, "text": _SECTION_TEXT.get(r.name, ""),
                 "tables": r.manifest.get("tables", []), "figures": r.manifest.get("figures", [])}
                for r in results]
    headline: dict[str, Any] = {}
    for r in results:
        headline.update(r.manifest.get("headline", {}))
    flat_cfg = {k: v for k, v in asdict(cfg).items()}
    report = build_report(out_dir, sections, title="myocollab demo: the whole method on simulated participants",
                          command=command, config=flat_cfg,
                          timings=[(r.title, r.seconds, r.cached) for r in results], headline=headline)
    write_json_atomic(out_dir / "summary.json", {"headline": headline, "config": flat_cfg,
                                                "stages": {r.name: {"seconds": r.seconds, "cached": r.cached}
                                                           for r in results}})
    return report, results


def load_summary(out_dir: Path) -> dict[str, Any]:
    """The ``summary.json`` of a finished run."""
    return dict(json.loads((out_dir / "summary.json").read_text()))

"""The controller comparison of section 4.5 (Table 4, Figure 13) and the participants of Table 5.

Protocol (no algorithm logic here; it wires the controllers of :mod:`myocollab.control`):

1. **Demonstrations and criteria.** ``N_DEMOS`` leader-follower demonstrations simulated with
   ``simulate_demos(N_DEMOS, seed=DEMO_SEED)``; the skill criteria ``extract_skill`` of them
   (the same as the environment's default criteria). Every constant a controller takes from
   data (fuzzy maxima, ADC gains, GPRIL training set) comes from these demonstrations.
2. **Controllers.** ``proposed`` (imitation actor-critic with fuzzy replay), ``ablation``
   (same learner, single buffer), ``ADC`` (Eq. 28), ``GPRIL`` (multi-model GPR) and,
   optionally, ``SAC`` (stable-baselines3), trained in the participant's world with the
   budget named by ``budget`` (:data:`BUDGETS`). Training episodes use seeds
   ``train_seed + k``; evaluation trials use ``EVAL_SEED_BASE + i`` — disjoint ranges.
3. **Trials.** Every controller runs the same seeded trials ``i = 0 .. trials-1``
   (``env.reset(seed=EVAL_SEED_BASE + i)``: the same operator noise and sensor noise seeds;
   the operator still reacts to each controller's motion). Per trial: comfort ``R_F`` (Eq. 13)
   and smoothness ``R_V`` (Eq. 16) over the whole trial against the demonstrations' criteria
   (``myocollab.skill.criteria.score_trial`` on the force the controller saw and the velocity
   it commanded — the same pairing as the demonstrations), assembly time (first insertion
   > 10 mm), assembly error (Eq. 29, final XY deviation), success (inserted without a 50 N
   stop within 30 s).
4. **Summary.** Mean, standard deviation and a 95 % t-interval of the mean per metric; time
   and error over the successful trials (the paper defines both only for a completed
   assembly), comfort and smoothness over all trials.

Force path: the true operator force plus sensor noise (``force_path="true"``) unless a
force-source factory is given — labelled in every output.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.atomic import write_text_atomic
from myocollab.control.baselines import AdaptiveAdmittanceController, GPRILController
from myocollab.control.demo_data import DemoSamples, resample_demos
from myocollab.control.fuzzy import FuzzySubMotionClassifier
from myocollab.control.train import (
    EnvFactory,
    TrainConfig,
    ac_config_from_demos,
    assembly_env_factory,
    curves_to_json,
    train_imitation_ac,
    train_sac,
    write_json_atomic,
)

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
CONTROLLER_ORDER: tuple[str, ...] = ("GPRIL", "ADC", "proposed", "ablation", "SAC")

N_DEMOS = 5
DEMO_SEED = 0
EVAL_SEED_BASE = 1_000_000


@dataclass(frozen=True)
class Budget:
    """Training budget of the learned controllers."""

    pretrain_iters: int
    task_episodes: int
    sac_steps: int
    gpril_samples_per_model: int


#: ``smoke``: seconds, for tests; ``quick``: minutes; ``full``: the longer run.
BUDGETS: dict[str, Budget] = {
    "smoke": Budget(pretrain_iters=60, task_episodes=1, sac_steps=300, gpril_samples_per_model=60),
    "quick": Budget(pretrain_iters=1500, task_episodes=6, sac_steps=3000, gpril_samples_per_model=200),
    "full": Budget(pretrain_iters=3000, task_episodes=30, sac_steps=15000, gpril_samples_per_model=400),
}


@dataclass
class TrialResult:
    """One evaluated trial."""

    controller: str
    trial: int
    seed: int
    comfort: float
    smoothness: float
    time_s: float | None
    error_mm: float
    success: bool
    safety_stop: bool
    duration_s: float
    aligned_fraction: float
    peak_contact_force_n: float


@dataclass
class Trace:
    """Operator force and robot speed over one trial (Figure 13)."""

    t_s: list[float] = field(default_factory=list)
    force_n: list[list[float]] = field(default_factory=list)
    velocity_m_s: list[list[float]] = field(default_factory=list)


def run_trial(env: Any, controller: Any, seed: int, criteria: Any, trial: int = 0, name: str = "") -> tuple[TrialResult, Trace]:
    """Run one trial of ``controller`` in ``env`` and score it.

    The controller sees the observation ``[F, dF]`` and its command goes to ``env.step``
    (the environment sanitises it again). Bounded by the environment's time limit.
    """
    from myocollab.skill.criteria import score_trial

    obs, _ = env.reset(seed=seed)
    controller.reset()
    obs = np.asarray(obs, dtype=np.float64)
    forces, vels, ts = [], [], []
    info: dict[str, Any] = {}
    done = False
    k = 0
    while not done:
        f, df = obs[:3].copy(), obs[3:6].copy()
        v = np.asarray(controller.act(f, df), dtype=np.float64).reshape(3)
        obs, _, term, trunc, info = env.step(v)
        obs = np.asarray(obs, dtype=np.float64)
        forces.append(f)
        vels.append(np.asarray(info["velocity_cmd"], dtype=np.float64))
        k += 1
        ts.append(float(info.get("t_s", k * 0.05)))
        done = bool(term or trunc)
    summary = info["trial"]
    scores = score_trial(np.asarray(forces), np.asarray(vels), criteria)
    ok = bool(summary["success"])
    res = TrialResult(
        controller=name,
        trial=trial,
        seed=seed,
        comfort=float(scores.comfort),
        smoothness=float(scores.smoothness),
        time_s=float(summary["assembly_time_s"]) if ok and summary["assembly_time_s"] is not None else None,
        error_mm=float(summary["assembly_error_mm"]),
        success=ok,
        safety_stop=bool(summary["safety_stop"]),
        duration_s=float(summary["duration_s"]),
        aligned_fraction=float(scores.aligned_fraction),
        peak_contact_force_n=float(summary["peak_contact_force_n"]),
    )
    trace = Trace(ts, np.asarray(forces).tolist(), np.asarray(vels).tolist())
    return res, trace


def mean_ci(values: Sequence[float], level: float = 0.95) -> dict[str, float | int | None]:
    """Mean, sample std and the ``level`` t-interval of the mean (None when fewer than 2 values)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"mean": None, "std": None, "ci_low": None, "ci_high": None, "n": 0}
    m = float(x.mean())
    if n < 2:
        return {"mean": m, "std": None, "ci_low": None, "ci_high": None, "n": n}
    sd = float(x.std(ddof=1))
    h = float(stats.t.ppf(0.5 + level / 2, n - 1) * sd / math.sqrt(n))
    return {"mean": m, "std": sd, "ci_low": m - h, "ci_high": m + h, "n": n}


def summarise(results: Sequence[TrialResult]) -> dict[str, Any]:
    """Per-metric statistics of one controller's trials (see the module docstring)."""
    ok = [r for r in results if r.success]
    succ = [1.0 if r.success else 0.0 for r in results]
    out = {
        "comfort": mean_ci([r.comfort for r in results]),
        "smoothness": mean_ci([r.smoothness for r in results]),
        "time_s": mean_ci([r.time_s for r in ok if r.time_s is not None]),
        "error_mm": mean_ci([r.error_mm for r in ok]),
        "success_rate": mean_ci(succ),
        "n_trials": len(results),
        "n_success": len(ok),
        "n_safety_stop": sum(r.safety_stop for r in results),
    }
    return out


def evaluate_controller(
    name: str,
    controller: Any,
    env_factory: EnvFactory,
    criteria: Any,
    trials: int,
    progress: Any | None = None,
) -> tuple[list[TrialResult], Trace]:
    """All trials of one controller; returns the results and the trace of trial 0."""
    env = env_factory("assembly")
    bar = progress.add_task(f"evaluate {name}", total=trials) if progress is not None else None
    results, first = [], Trace()
    for i in range(trials):
        r, tr = run_trial(env, controller, EVAL_SEED_BASE + i, criteria, trial=i, name=name)
        results.append(r)
        if i == 0:
            first = tr
        if progress is not None and bar is not None:
            progress.advance(bar)
    env.close()
    return results, first


@dataclass
class ParticipantSetup:
    """The world of one simulated participant."""

    participant_seed: int
    criteria: Any
    samples: DemoSamples
    env_factory: EnvFactory
    force_path_label: str


def prepare_participant(
    participant_seed: int,
    force_source_factory: Callable[[], Any] | None = None,
    n_demos: int = N_DEMOS,
    demo_seed: int = DEMO_SEED,
) -> ParticipantSetup:
    """Demonstrations, criteria and the environment factory for one participant."""
    from myocollab.sim.assembly.config import AssemblyConfig
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    cfg = AssemblyConfig()
    demos = simulate_demos(n_demos, seed=demo_seed, config=cfg)
    criteria = extract_skill(demos, cfg.control_cycle_s)
    samples = resample_demos(demos, cfg.control_cycle_s)
    factory = assembly_env_factory(participant_seed, criteria=criteria, config=cfg, force_source_factory=force_source_factory)
    label = "estimated (EMG force model)" if force_source_factory is not None else "true force + sensor noise"
    return ParticipantSetup(participant_seed, criteria, samples, factory, label)


def build_controllers(
    setup: ParticipantSetup,
    budget: Budget,
    seed: int,
    out_dir: Path | None,
    include: Sequence[str] = CONTROLLER_ORDER,
    progress: Any | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fit/train every requested controller; returns ``(controllers, training_info)``."""
    controllers: dict[str, Any] = {}
    info: dict[str, Any] = {}
    clf = FuzzySubMotionClassifier.from_forces(*setup.samples.pooled()[:2])
    for name in include:
        t0 = time.perf_counter()
        if name == "ADC":
            adc = AdaptiveAdmittanceController.from_demonstrations(setup.samples)
            controllers[name] = adc
            info[name] = {"constants": adc.to_json()}
        elif name == "GPRIL":
            gp = GPRILController(max_samples_per_model=budget.gpril_samples_per_model, random_state=seed).fit(setup.samples, clf)
            controllers[name] = gp
            info[name] = {"samples_per_sub_motion": gp.n_samples_.tolist()}
        elif name in ("proposed", "ablation"):
            cfg = ac_config_from_demos(setup.samples, fuzzy_replay=(name == "proposed"))
            tc = TrainConfig(pretrain_iters=budget.pretrain_iters, task_episodes=budget.task_episodes, seed=seed)
            sub = out_dir / f"train_{name}" if out_dir is not None else None
            res = train_imitation_ac(setup.env_factory, cfg, tc, out_dir=sub, progress=progress)
            controllers[name] = res.controller(name)
            info[name] = {"ac_config": cfg.to_json(), "curves": curves_to_json(res.curves, tc)}
        elif name == "SAC":
            sub = out_dir / "train_SAC" if out_dir is not None else None
            controllers[name] = train_sac(
                setup.env_factory, clf.force_max_n, clf.dforce_max_n, total_steps=budget.sac_steps, seed=seed, out_dir=sub
            )
            info[name] = {"total_steps": budget.sac_steps}
        else:
            raise ValueError(f"unknown controller {name!r}; choose from {CONTROLLER_ORDER}")
        info[name]["fit_seconds"] = time.perf_counter() - t0
    return controllers, info


def run_assembly_compare(
    out_dir: str | Path,
    trials: int = 30,
    participants: int = 1,
    budget: str = "quick",
    seed: int = 0,
    include: Sequence[str] = CONTROLLER_ORDER,
    progress: Any | None = None,
    force_source_factories: Sequence[Callable[[], Any] | None] | None = None,
) -> dict[str, Any]:
    """Train every controller and evaluate them on the same seeded trials (Table 4 / Table 5).

    Parameters
    ----------
    out_dir : path
        Results go here: ``assembly_compare.json|csv|md``, ``figure13.png``, training folders.
    trials : int
        Evaluation trials per controller (paper: 30).
    participants : int
        1 = Table 4 for participant 1; 2 = also Table 5 (the proposed model per participant).
    budget : {"quick", "full"}
        Training budget (:data:`BUDGETS`).
    seed : int
        Training seed.
    include : sequence of str
        Controllers to run (Table 4 order).
    progress : rich.progress.Progress, optional
        Progress bars.
    force_source_factories : sequence, optional
        Per participant, a factory of ForceSource for the estimated-force path (None entries:
        true force + sensor noise).

    Returns
    -------
    dict
        The JSON written to ``assembly_compare.json``.
    """
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if participants not in (1, 2):
        raise ValueError(f"participants must be 1 or 2, got {participants}")
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {sorted(BUDGETS)}, got {budget!r}")
    unknown = [n for n in include if n not in CONTROLLER_ORDER]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; choose from {CONTROLLER_ORDER}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    b = BUDGETS[budget]
    t_start = time.perf_counter()
    result: dict[str, Any] = {
        "protocol": {
            "trials": trials,
            "participants": participants,
            "budget": budget,
            "budget_detail": asdict(b),
            "seed": seed,
            "n_demos": N_DEMOS,
            "demo_seed": DEMO_SEED,
            "eval_seed_base": EVAL_SEED_BASE,
            "controllers": list(include),
        },
        "paper_table4": PAPER_TABLE4,
        "paper_table5": PAPER_TABLE5,
        "participants": {},
    }
    traces: dict[str, Trace] = {}
    for p in range(1, participants + 1):
        fsf = force_source_factories[p - 1] if force_source_factories is not None else None
        setup = prepare_participant(participant_seed=p, force_source_factory=fsf)
        names = list(include) if p == 1 else ["proposed"]
        pdir = out / f"participant_{p}"
        controllers, info = build_controllers(setup, b, seed, pdir, names, progress)
        eval_t0 = time.perf_counter()
        per: dict[str, Any] = {}
        for name in names:
            t0 = time.perf_counter()
            res, trace = evaluate_controller(name, controllers[name], setup.env_factory, setup.criteria, trials, progress)
            per[name] = {
                "summary": summarise(res),
                "trials": [asdict(r) for r in res],
                "training": info[name],
                "eval_seconds": time.perf_counter() - t0,
            }
            if p == 1:
                traces[name] = trace
        result["participants"][str(p)] = {
            "participant_seed": setup.participant_seed,
            "force_path": setup.force_path_label,
            "controllers": per,
            "eval_seconds": time.perf_counter() - eval_t0,
        }
    result["wall_seconds"] = time.perf_counter() - t_start
    result["figure13_traces"] = {k: asdict(v) for k, v in traces.items()}

    write_json_atomic(out / "assembly_compare.json", result)
    write_text_atomic(out / "assembly_compare.csv", table_csv(result))
    write_text_atomic(out / "assembly_compare.md", table_markdown(result))
    try:
        from myocollab.report.control import plot_figure13

        plot_figure13(result, out / "figure13.png")
        result["figure13"] = str(out / "figure13.png")
    except Exception as exc:  # a missing figure must not lose the measured table
        result["figure13_error"] = repr(exc)
    return result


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
    return ["Metric", *names], rows


def table5_rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Table 5 as (columns, rows): the proposed model per participant (empty rows for one participant)."""
    rows = []
    if len(result["participants"]) > 1:
        for key, part in result["participants"].items():
            s = part["controllers"]["proposed"]["summary"]
            paper5 = PAPER_TABLE5.get(f"participant {key}", {})
            rows.append([f"{key} (seed {part['participant_seed']})", part["force_path"],
                         *[_cell(s[m], m, paper5.get(m)) for m in METRICS]])
    return ["Participant", "force path", *[METRIC_LABELS[m] for m in METRICS]], rows


def table_markdown(result: dict[str, Any]) -> str:
    """Table 4 (and Table 5) as Markdown: ours (mean ± std [95 % CI]) beside the paper's."""
    proto = result["protocol"]
    p1 = result["participants"]["1"]
    cols, rows = table4_rows(result)
    lines = [f"### Table 4 — {proto['trials']} trials per controller, participant 1, force path: {p1['force_path']}",
             "", "Ours: mean ± std [95 % CI of the mean]; paper value in parentheses. "
             "Time and error over successful trials.", "",
             "| " + " | ".join(cols) + " |", "|---|" + "---|" * (len(cols) - 1)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines.append("")
    cols5, rows5 = table5_rows(result)
    if rows5:
        lines += ["### Table 5 — the proposed model per simulated participant", "",
                  "| " + " | ".join(cols5) + " |", "|---|" + "---|" * (len(cols5) - 1)]
        lines += ["| " + " | ".join(r) + " |" for r in rows5]
        lines.append("")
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
                paper = PAPER_TABLE4.get(name, {}).get(m) if key == "1" else PAPER_TABLE5.get(f"participant {key}", {}).get(m)
                w.writerow([key, name, m, s["mean"], s["std"], s["ci_low"], s["ci_high"], s["n"], paper])
    return buf.getvalue()


def load_result(path: str | Path) -> dict[str, Any]:
    """Read an ``assembly_compare.json``."""
    return json.loads(Path(path).read_text())


__all__ = [
    "BUDGETS",
    "PAPER_TABLE4",
    "PAPER_TABLE5",
    "Budget",
    "TrialResult",
    "run_assembly_compare",
    "run_trial",
    "summarise",
    "mean_ci",
    "table_markdown",
    "table_csv",
]


def reward_probe(
    controllers: dict[str, Any],
    participant_seed: int = 1,
    seed: int = 123,
    modes: Sequence[str] = ("pretrain", "assembly"),
) -> list[dict[str, Any]]:
    """Mean per-axis expert reward (Eq. 18) that fixed controllers earn in one episode per mode.

    A diagnostic of the reward itself: which behaviour does the per-cycle reward prefer? Uses
    the environment's default criteria and the true-force path; one episode per (mode,
    controller) with ``env.reset(seed=seed)``.

    Returns
    -------
    list of dict
        ``mode``, ``controller``, ``reward_axes`` (3,), ``success``, ``cycles``.
    """
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    rows = []
    for mode in modes:
        for name, ctl in controllers.items():
            env = CollabAssemblyEnv(participant_seed=participant_seed, mode=mode)
            obs, _ = env.reset(seed=seed)
            ctl.reset()
            rs: list[np.ndarray] = []
            info: dict[str, Any] = {}
            done = False
            while not done:  # bounded by the time limit
                obs, _, te, tr, info = env.step(ctl.act(obs[:3], obs[3:6]))
                rs.append(info["reward_axes"])
                done = bool(te or tr)
            env.close()
            rows.append({
                "mode": mode,
                "controller": name,
                "reward_axes": np.mean(rs, axis=0).tolist(),
                "success": bool(info["trial"]["success"]),
                "cycles": len(rs),
            })
    return rows


class FunctionController:
    """A fixed force-to-speed map as a Controller (for :func:`reward_probe`)."""

    def __init__(self, fn: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        self.fn = fn

    def reset(self) -> None:
        """Stateless."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """``sanitize_velocity(fn(F, dF))``."""
        from myocollab.safety import sanitize_velocity

        return sanitize_velocity(self.fn(np.asarray(force_n), np.asarray(dforce_n))).velocity_m_s


def probe_controllers(checkpoint: str | Path | None = None) -> dict[str, Any]:
    """The fixed policies of the reward probe: zero, sign (bang-bang), 1 mm/s/N, and optionally a checkpoint."""
    ctls: dict[str, Any] = {
        "zero speed": FunctionController(lambda f, df: np.zeros(3)),
        "bang-bang 0.02*sign(F)": FunctionController(lambda f, df: 0.02 * np.sign(f)),
        "proportional 1 mm/s per N": FunctionController(lambda f, df: 0.001 * f),
    }
    if checkpoint is not None:
        from myocollab.control.actor_critic import ImitationACController

        ctls[f"learned ({Path(checkpoint).name})"] = ImitationACController.load(checkpoint)
    return ctls

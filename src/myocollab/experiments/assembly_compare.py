"""The controller comparison of section 4.5 (Table 4, Figure 13) and the participants of Table 5.

Protocol (no algorithm logic here; it wires :mod:`myocollab.control`):

1. **Demonstrations and criteria.** ``N_DEMOS`` leader-follower demonstrations simulated with
   ``simulate_demos(N_DEMOS, seed=DEMO_SEED)``; the skill criteria ``extract_skill`` of them
   (the same as the environment's default criteria). Every constant a controller takes from
   data (fuzzy maxima, ADC gains, GPRIL training set, the warm starts) comes from these.
2. **Controllers.** The rows of :data:`myocollab.control.registry.CONTROLLERS`, built with
   :func:`~myocollab.control.registry.build_controller` in the participant's world with the
   budget named by ``budget``. Training episodes use seeds ``seed + k``; evaluation trials use
   ``EVAL_SEED_BASE + i`` — disjoint ranges.
3. **Trials and statistics.** :mod:`myocollab.control.evaluation` (the same seeded trials for
   every controller; whole-trial comfort and smoothness, time, error, success; mean, std and a
   95 % t-interval).
4. **Tables.** :mod:`myocollab.experiments.assembly_tables` (Table 4, Table 5 beside the paper).

Participant 1 runs every requested controller (Table 4); participants 2..N run the Table 5
controllers (default ``proposed`` and ``ADC``). Force path: the true operator force plus sensor
noise unless a force-source factory is given per participant — labelled in every output.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from myocollab.atomic import write_text_atomic
from myocollab.control.damping import is_damping_scale
from myocollab.control.deadband import DescentDeadband, deadband_env_factory
from myocollab.control.demo_data import DemoSamples, resample_demos
from myocollab.control.evaluation import (
    EVAL_SEED_BASE,
    Trace,
    TrialResult,
    evaluate_controller,
    mean_ci,
    run_trial,
    summarise,
)
from myocollab.control.lowpass import ForceLowPass, lowpass_env_factory
from myocollab.control.registry import BUDGETS, CONTROLLER_ORDER, Budget, BuildContext, build_controller
from myocollab.control.train import assembly_env_factory, write_json_atomic
from myocollab.control.wrappers import wrap_controller
from myocollab.experiments.assembly_tables import (
    FORCE_PATH_LABELS,
    METRIC_LABELS,
    METRICS,
    PAPER_TABLE4,
    PAPER_TABLE5,
    format_stat,
    table4_rows,
    table5_rows,
    table_csv,
    table_markdown,
)
from myocollab.interfaces import EnvFactory
from myocollab.rig import Rig, RigMismatch
from myocollab.sim.assembly.env import DEFAULT_CRITERIA_N, DEFAULT_CRITERIA_SEED
from myocollab.skill.reward import PAPER_READING, RewardReading

#: Demonstrations per run when none are passed in: the environment's default criteria's.
N_DEMOS = DEFAULT_CRITERIA_N
DEMO_SEED = DEFAULT_CRITERIA_SEED
#: Controllers of Table 5 (participants 2..N).
TABLE5_CONTROLLERS: tuple[str, ...] = ("proposed", "ADC")
# the controllers ``policy_damping`` applies to (the deviation was screened on the proposed controller only)
DAMPED_CONTROLLERS: tuple[str, ...] = ("proposed",)

__all__ = [
    "BUDGETS",
    "CONTROLLER_ORDER",
    "DAMPED_CONTROLLERS",
    "EVAL_SEED_BASE",
    "METRICS",
    "METRIC_LABELS",
    "PAPER_TABLE4",
    "PAPER_TABLE5",
    "Budget",
    "ParticipantSetup",
    "Trace",
    "TrialResult",
    "evaluate_controller",
    "format_stat",
    "load_result",
    "mean_ci",
    "participant_list",
    "prepare_participant",
    "run_assembly_compare",
    "run_trial",
    "summarise",
    "table4_rows",
    "table5_rows",
    "table_csv",
    "table_markdown",
    "wrap_controller",
]


@dataclass
class ParticipantSetup:
    """The world of one simulated participant."""

    participant_seed: int
    criteria: Any
    samples: DemoSamples
    env_factory: EnvFactory
    force_path_label: str
    reward: RewardReading = PAPER_READING
    rig: Rig | None = None


def prepare_participant(
    participant_seed: int,
    force_source_factory: Callable[[], Any] | None = None,
    n_demos: int = N_DEMOS,
    demo_seed: int = DEMO_SEED,
    reward: RewardReading = PAPER_READING,
    arm: str = "light",
    demos: Sequence[Any] | None = None,
    criteria: Any = None,
    rig: Rig | None = None,
) -> ParticipantSetup:
    """Demonstrations, criteria and the environment factory for one participant (``arm``: its arm backend).

    ``demos`` and ``criteria`` (given together) reuse demonstrations and skill criteria computed
    once elsewhere (the demo's skill cell) instead of simulating ``n_demos`` with ``demo_seed``;
    the same criteria object then rewards the learners (the env's expert reward) and scores
    every controller (the report). ``rig`` (default: the default rig of ``participant_seed`` and
    ``arm``) sets the world's timing and safety limits and the participant; its participant must
    be ``participant_seed`` on ``arm``, and given criteria must be of its cycle and speed limit
    (:class:`~myocollab.rig.RigMismatch` otherwise, both values named).
    """
    from myocollab.sim.assembly.config import AssemblyConfig
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    if rig is None:
        rig = Rig.build(participant_seed=participant_seed, arm=arm)
    elif (rig.participant.seed, rig.participant.arm) != (participant_seed, arm):
        raise RigMismatch(
            f"prepare_participant: participant {participant_seed} on the {arm!r} arm, but the rig is participant "
            f"{rig.participant.seed} on the {rig.participant.arm!r} arm"
        )
    cfg = AssemblyConfig.from_rig(rig)
    if (demos is None) != (criteria is None):
        raise ValueError("prepare_participant: give demos and criteria together (or neither)")
    if demos is None:
        demos = simulate_demos(n_demos, seed=demo_seed, config=cfg)
        criteria = extract_skill(demos, rig=rig)
    else:
        criteria.check_rig(rig, what="the skill criteria passed in")
    samples = resample_demos(demos, cfg.control_cycle_s)
    factory, label = _force_path_env(participant_seed, criteria, cfg, force_source_factory, reward, rig)
    return ParticipantSetup(participant_seed, criteria, samples, factory, label, reward, rig)


def _force_path_env(
    participant_seed: int, criteria: Any, cfg: Any, force_source_factory: Callable[[], Any] | None,
    reward: RewardReading, rig: Rig,
) -> tuple[EnvFactory, str]:
    """The environment factory of one participant's world on a force path, and that path's label.

    ``force_source_factory`` None: the true force plus sensor noise; else the estimate of the
    ForceSource it returns. The one place both are made (:func:`prepare_participant`,
    :func:`_with_force_path`).
    """
    factory = assembly_env_factory(
        participant_seed, criteria=criteria, config=cfg, force_source_factory=force_source_factory, reward_reading=reward,
        rig=rig,
    )
    label = FORCE_PATH_LABELS["estimated" if force_source_factory is not None else "true"]
    return factory, label


def _with_force_path(setup: ParticipantSetup, force_source_factory: Callable[[], Any] | None) -> ParticipantSetup:
    """``setup`` on another force path: its criteria, demonstration samples, reward and rig reused
    (nothing resampled or re-checked); only the environment factory and its label are new."""
    from myocollab.sim.assembly.config import AssemblyConfig

    if setup.rig is None:
        raise ValueError("_with_force_path: the setup has no rig (prepare_participant always sets one)")
    factory, label = _force_path_env(setup.participant_seed, setup.criteria, AssemblyConfig.from_rig(setup.rig),
                                     force_source_factory, setup.reward, setup.rig)
    return replace(setup, env_factory=factory, force_path_label=label)


def build_controllers(
    setup: ParticipantSetup,
    budget: Budget,
    seed: int,
    out_dir: Path | None,
    include: Sequence[str] = CONTROLLER_ORDER,
    progress: Any | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fit/train every requested controller; returns ``(controllers, training_info)``."""
    ctx = BuildContext(setup.samples, setup.env_factory, budget, seed, out_dir, progress, setup.reward, setup.rig)
    controllers: dict[str, Any] = {}
    info: dict[str, Any] = {}
    for name in include:
        controllers[name], info[name] = build_controller(name, ctx)
    return controllers, info


def participant_list(participants: int | Sequence[int]) -> list[int]:
    """The participant seeds of a run: ``N`` -> ``[1, ..., N]``; a sequence -> itself (checked).

    Raises ``ValueError`` for N < 1, an empty sequence, a seed < 1 or not an integer, or a repeat.
    """
    if isinstance(participants, bool):
        raise ValueError(f"participants must be an int >= 1 or a list of participant seeds, got {participants!r}")
    if isinstance(participants, int):
        if participants < 1:
            raise ValueError(f"participants must be >= 1, got {participants}")
        return list(range(1, participants + 1))
    plist = list(participants)
    if not plist:
        raise ValueError("participants: the list of participant seeds is empty")
    bad = [p for p in plist if isinstance(p, bool) or not isinstance(p, int) or p < 1]
    if bad:
        raise ValueError(f"participants: every participant seed must be an integer >= 1, got {bad}")
    if len(set(plist)) != len(plist):
        raise ValueError(f"participants: a participant is listed twice in {plist}")
    return plist


def run_assembly_compare(
    out_dir: str | Path,
    trials: int = 30,
    participants: int | Sequence[int] = 1,
    budget: str = "quick",
    seed: int = 0,
    include: Sequence[str] = CONTROLLER_ORDER,
    progress: Any | None = None,
    force_source_factories: Sequence[Callable[[], Any] | None] | None = None,
    reward: RewardReading = PAPER_READING,
    table5_controllers: Sequence[str] = TABLE5_CONTROLLERS,
    arm: str = "light",
    demos: Sequence[Any] | None = None,
    criteria: Any = None,
    rig: Rig | None = None,
    eval_workers: int = 1,
    descent_deadband: DescentDeadband | None = None,
    deadband_in_training: bool = False,
    force_lowpass: ForceLowPass | None = None,
    lowpass_in_training: bool = False,
    calibration: Mapping[str, Any] | None = None,
    train_force_path: str | None = None,
    policy_damping: float | None = None,
) -> dict[str, Any]:
    """Train every controller and evaluate them on the same seeded trials (Table 4 / Table 5).

    Parameters
    ----------
    out_dir : path
        Results go here: ``assembly_compare.json|csv|md``, ``figure13.png``, training folders.
    trials : int
        Evaluation trials per controller (paper: 30).
    participants : int or sequence of int
        1 = Table 4 for participant 1; N > 1 = also Table 5 (``table5_controllers`` for
        participants 2..N, simulated participants with seeds 2..N). A sequence names the
        participants (seeds >= 1, no repeats), e.g. ``[4, 5, 6]``: participant 1, if among them,
        runs ``include`` (Table 4), every other one ``table5_controllers``.
    budget : {"smoke", "quick", "full"}
        Training budget (:data:`BUDGETS`).
    seed : int
        Training seed.
    include : sequence of str
        Controllers of Table 4 (participant 1).
    progress : rich.progress.Progress, optional
        Progress bars.
    force_source_factories : sequence, optional
        Per participant, a factory of ForceSource for the estimated-force path (None entries:
        true force + sensor noise).
    reward : RewardReading
        Reading of the expert reward the learners train on (default: the paper reading).
    table5_controllers : sequence of str
        Controllers run for participants 2..N.
    arm : str
        Arm backend of every participant (ignored when ``rig`` is given: the rig's).
    demos, criteria : optional
        Demonstrations and their skill criteria computed once for the run (given together):
        every participant's controllers are warm-started from these demonstrations, rewarded
        with these criteria and scored against them. Default: ``N_DEMOS`` demonstrations of
        seed ``DEMO_SEED``, simulated and extracted once here.
    rig : Rig, optional
        The run's rig (timing, safety limits, arm); participant ``p`` runs on
        ``rig.with_participant(seed=p)``. Stored in the result (``protocol.rig``).
    eval_workers : int
        Processes evaluating each controller's trials (:func:`evaluate_controller`'s
        ``workers``; the results are the serial ones, only ``eval_seconds`` changes).
    descent_deadband : DescentDeadband, optional
        A documented deviation (:mod:`myocollab.control.deadband`): every controller is
        evaluated seeing the force through this lateral deadband during downward pushes (training
        is unchanged). Default: none (the paper's controllers). Stored in ``protocol``.
    deadband_in_training : bool
        A further deviation (needs ``descent_deadband``): the learned controllers are also
        trained seeing the force through it (their training envs wrapped in
        :class:`~myocollab.control.deadband.DeadbandObservation`: force and dforce exactly as
        :class:`~myocollab.control.deadband.DeadbandController` gives them at evaluation; the
        demonstrations of the warm start are unchanged). Default off; stored in ``protocol``
        only when on.
    force_lowpass : ForceLowPass, optional
        A documented deviation (:mod:`myocollab.control.lowpass`): every controller is evaluated
        seeing the force through this causal low-pass (before the deadband, when both are given).
        Default: none (the paper's controllers). Stored in ``protocol`` only when given.
    lowpass_in_training : bool
        A further deviation (needs ``force_lowpass``): the learned controllers are also trained
        seeing the force through it (:class:`~myocollab.control.lowpass.LowPassObservation`, inside
        the deadband's wrapper when ``deadband_in_training``). Default off.
    calibration : mapping, optional
        How the caller calibrated the force models behind ``force_source_factories``: its
        options that differ from their defaults, or the saved model folders it loaded
        (:func:`~myocollab.experiments.calibration.calibration_record`, e.g. ``rehearsal_trials``,
        ``force_models``).
        Stored as ``protocol["calibration"]`` only when non-empty (default results keep their
        exact JSON).
    train_force_path : {None, "true", "estimated"}
        The force path the learned controllers are *trained* on. ``None`` (default): each
        participant's evaluation path (its entry of ``force_source_factories``), today's
        behaviour. ``"true"``: a documented deviation for the estimated path: the training envs
        get the true force plus sensor noise (the force sensor a calibration needs is on during
        training in simulation) while the trials still run on the estimate; the deadband and
        low-pass training wrappers apply on top as before (``deadband_in_training`` then trains
        through the deadband on the true force). ``"estimated"``: every participant needs a
        force-source factory (``ValueError`` otherwise); the same as the default. A value equal
        to a participant's evaluation path is a no-op; ``protocol["train_force_path"]`` is
        written only when training differs from evaluation for some participant.

    policy_damping : float, optional
        A documented deviation (:mod:`myocollab.control.damping`): the controllers in
        :data:`DAMPED_CONTROLLERS` (the proposed controller) are evaluated with this multiple of
        ADC's derivative term (Eq. 28's ``k_d(F) dF/dt``, ADC fitted to the same demonstrations)
        added to their command, inside the deadband and low-pass (training is unchanged). Default:
        none (the paper's controller). Stored in ``protocol`` only when given.

    Returns
    -------
    dict
        The JSON written to ``assembly_compare.json``.
    """
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    plist = participant_list(participants)
    if budget not in BUDGETS:
        raise ValueError(f"budget must be one of {sorted(BUDGETS)}, got {budget!r}")
    unknown = [n for n in [*include, *table5_controllers] if n not in CONTROLLER_ORDER]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; choose from {list(CONTROLLER_ORDER)}")
    if force_source_factories is not None and len(force_source_factories) != len(plist):
        raise ValueError(f"{len(force_source_factories)} force-source factories for {len(plist)} participant(s) {plist}")
    if (demos is None) != (criteria is None):
        raise ValueError("run_assembly_compare: give demos and criteria together (or neither)")
    if deadband_in_training and descent_deadband is None:
        raise ValueError("run_assembly_compare: deadband_in_training=True needs a descent_deadband")
    if lowpass_in_training and force_lowpass is None:
        raise ValueError("run_assembly_compare: lowpass_in_training=True needs a force_lowpass")
    if policy_damping is not None and not is_damping_scale(policy_damping):
        raise ValueError(f"run_assembly_compare: policy_damping must be a finite number > 0 (or None), got {policy_damping!r}")
    if train_force_path not in (None, "true", "estimated"):
        raise ValueError(f"run_assembly_compare: train_force_path must be None, 'true' or 'estimated', "
                         f"got {train_force_path!r}")
    if train_force_path == "estimated" and (force_source_factories is None or None in force_source_factories):
        raise ValueError("run_assembly_compare: train_force_path='estimated' needs a force-source factory (a force "
                         "model) for every participant")
    rig = rig if rig is not None else Rig.build(arm=arm)
    arm = rig.participant.arm
    if force_lowpass is not None and abs(force_lowpass.cycle_s - rig.timing.control_cycle_s) > 1e-12:
        raise ValueError(f"force_lowpass.cycle_s {force_lowpass.cycle_s:g} s differs from the rig's control cycle "
                         f"{rig.timing.control_cycle_s:g} s")
    simulated = demos is None
    if demos is None:
        from myocollab.sim.assembly.config import AssemblyConfig
        from myocollab.sim.assembly.demos import simulate_demos
        from myocollab.skill.criteria import extract_skill

        demos = simulate_demos(N_DEMOS, seed=DEMO_SEED, config=AssemblyConfig.from_rig(rig))
        criteria = extract_skill(demos, rig=rig)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    b = BUDGETS[budget]
    t_start = time.perf_counter()
    result: dict[str, Any] = {
        "protocol": {
            "trials": trials,
            "participants": participants if isinstance(participants, int) else plist,
            "budget": budget,
            "budget_detail": asdict(b),
            "seed": seed,
            "n_demos": len(demos),
            "demo_seed": DEMO_SEED if simulated else None,
            "eval_seed_base": EVAL_SEED_BASE,
            "controllers": list(include),
            "table5_controllers": list(table5_controllers),
            "reward_reading": reward.name,
            "arm": arm,
            "rig": rig.to_dict(),
            "criteria": criteria.to_dict(),
        },
        "paper_table4": PAPER_TABLE4,
        "paper_table5": PAPER_TABLE5,
        "participants": {},
    }
    if descent_deadband is not None:  # only then: default results keep their exact JSON
        result["protocol"]["descent_deadband"] = descent_deadband.to_dict()
    if deadband_in_training:
        result["protocol"]["deadband_in_training"] = True
    if force_lowpass is not None:
        result["protocol"]["force_lowpass"] = force_lowpass.to_dict()
    if lowpass_in_training:
        result["protocol"]["lowpass_in_training"] = True
    if policy_damping is not None:
        result["protocol"]["policy_damping"] = {"scale": float(policy_damping), "controllers": list(DAMPED_CONTROLLERS)}
    if calibration:
        result["protocol"]["calibration"] = dict(calibration)
    if train_force_path == "true" and force_source_factories is not None and any(
            f is not None for f in force_source_factories):  # only when training differs from evaluation
        result["protocol"]["train_force_path"] = "true"
    traces: dict[str, Trace] = {}
    for k, p in enumerate(plist):
        fsf = force_source_factories[k] if force_source_factories is not None else None
        setup = prepare_participant(participant_seed=p, force_source_factory=fsf, reward=reward, arm=arm,
                                    demos=demos, criteria=criteria, rig=rig.with_participant(seed=p))
        names = list(include) if p == 1 else list(table5_controllers)
        pdir = out / f"participant_{p}"
        train_setup = setup  # evaluation below keeps setup's own envs (the filters wrap the controllers there)
        if train_force_path == "true" and fsf is not None:  # train on the true force, evaluate on the estimate
            train_setup = _with_force_path(setup, None)
        if lowpass_in_training and force_lowpass is not None:
            train_setup = replace(train_setup, env_factory=lowpass_env_factory(train_setup.env_factory, force_lowpass))
        if deadband_in_training and descent_deadband is not None:
            train_setup = replace(train_setup, env_factory=deadband_env_factory(train_setup.env_factory, descent_deadband))
        controllers, info = build_controllers(train_setup, b, seed, pdir, names, progress)
        eval_t0 = time.perf_counter()
        per: dict[str, Any] = {}
        for name in names:
            t0 = time.perf_counter()
            damping = None
            if policy_damping is not None and name in DAMPED_CONTROLLERS:
                adc = build_controller("ADC", BuildContext(setup.samples, setup.env_factory, b, seed, None, None,
                                                           setup.reward, setup.rig))[0]  # the ADC row's constants
                damping = (adc, policy_damping)
            ctl = wrap_controller(controllers[name], descent_deadband, force_lowpass, damping)
            res, trace = evaluate_controller(name, ctl, setup.env_factory, setup.criteria, trials, progress,
                                             workers=eval_workers)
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
        if train_setup.force_path_label != setup.force_path_label:  # only then: default results keep their JSON
            result["participants"][str(p)]["training_force_path"] = train_setup.force_path_label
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


def load_result(path: str | Path) -> dict[str, Any]:
    """Read an ``assembly_compare.json``."""
    return json.loads(Path(path).read_text())

"""CLI commands: ``myocollab control ...`` (train, plot) and ``myocollab assembly ...`` (compare)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from myocollab.cli._common import ARM_NAMES_HELP, RIG_HELP, console, fail, load_rig, seed_everything
from myocollab.config import DEADBAND_DOWN_N

app = typer.Typer(no_args_is_help=True)
assembly_app = typer.Typer(no_args_is_help=True)


def _progress() -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
    )


def _force_source_factory(force_model: Path | None, rig: Any = None) -> Any:
    """Factory of StreamingForceEstimator for a saved force model, or None (true-force path).

    ``force_model`` may name several model folders joined by commas (``A,B,C``): a seed ensemble,
    whose estimates are averaged every cycle (:mod:`myocollab.force.ensemble`; a
    documented deviation). With ``rig``, a model trained for another EMG or model rate is refused
    (both values named).
    """
    if force_model is None:
        return None
    from myocollab.force.base import ForceEstimator
    from myocollab.force.ensemble import ensemble_factory

    paths = _model_members(force_model)
    try:
        if not paths:
            raise ValueError("no model folder named")
        if rig is not None:
            for p in paths:
                ForceEstimator.load(p, rig=rig)
        return ensemble_factory(paths, fs_hz=None if rig is None else rig.timing.emg_fs_hz)
    except (OSError, ValueError) as exc:
        fail(f"--force-model {force_model}: cannot load the force model: {exc}")


def _model_members(force_model: Path) -> list[Path]:
    """The model folders of one ``--force-model`` value (``A,B,C``: a seed ensemble), split as the
    runtime's ``force.model_path`` (:func:`myocollab.runtime.config.split_model_paths`: blanks
    around a path ignored, an empty member refused naming the option)."""
    from myocollab.runtime.config import split_model_paths

    try:
        return [Path(p) for p in split_model_paths(str(force_model), "--force-model")]
    except ValueError as exc:
        fail(str(exc))


#: ``assembly compare``'s Table 4 controllers (participant 1) when ``--controllers`` is not given.
TABLE4_DEFAULT: tuple[str, ...] = ("GPRIL", "ADC", "proposed", "proposed-literal", "ablation", "no-bc", "SAC")


def _parse_participants(text: str) -> tuple[list[int], int | list[int]]:
    """``--participants``: ``N`` -> participants 1..N; ``a,b,c`` (or ``a,``) -> those seeds.

    Returns ``(participant seeds, argument for run_assembly_compare)``; exits with a message naming the
    option for anything else.
    """
    from myocollab.experiments.assembly_compare import participant_list

    raw = text.strip()
    try:
        if "," in raw:
            arg: int | list[int] = [int(t) for t in (x.strip() for x in raw.split(",")) if t]
        else:
            arg = int(raw)
    except ValueError:
        fail(f"--participants: expected N or a comma-separated list of participant seeds such as 4,5,6, got {text!r}")
    try:
        return participant_list(arg), arg
    except ValueError as exc:
        fail(f"--participants must be >= 1 (or a list of distinct seeds >= 1): {exc}")
    raise AssertionError  # unreachable: fail() exits


@app.command("train")
def train(
    out: Path = typer.Option(..., "--out", help="Output folder (checkpoint/, model/, curves.json, figure12.png)."),
    pretrain_iters: int = typer.Option(2000, "--pretrain-iters", help="Pre-training control cycles (X axis only)."),
    task_episodes: int = typer.Option(40, "--task-episodes", help="Task-training episodes in the assembly world."),
    participant: int = typer.Option(1, "--participant", help="Simulated participant seed."),
    force_model: Path | None = typer.Option(None, "--force-model", help="Saved force model folder: train on the EMG-estimated force."),
    true_force: bool = typer.Option(False, "--true-force", help="Use the true force plus sensor noise (the default without --force-model)."),
    no_fuzzy: bool = typer.Option(False, "--no-fuzzy", help="Single replay buffer (the paper's ablation model)."),
    variant: str = typer.Option(
        "proposed", "--variant",
        help="proposed | proposed-literal (Eq. 19-27 as written) | ablation | no-bc. --no-fuzzy = ablation.",
    ),
    seed: int = typer.Option(0, "--seed", help="Training seed."),
    resume: bool = typer.Option(False, "--resume", help="Continue from OUT/checkpoint when present."),
    rig_file: Path | None = typer.Option(None, "--rig", help=RIG_HELP + " --participant sets its participant."),
) -> None:
    """Pre-train and task-train the imitation actor-critic (paper section 4.4)."""
    import torch

    from myocollab.control.registry import BUDGETS, BuildContext, actor_critic_config
    from myocollab.control.train import TrainConfig, curves_to_json, train_imitation_ac
    from myocollab.experiments.assembly_compare import prepare_participant
    from myocollab.report.control import plot_reward_curves

    if force_model is not None and true_force:
        fail("--force-model and --true-force are mutually exclusive")
    if no_fuzzy:
        variant = "ablation"
    if variant not in ("proposed", "proposed-literal", "ablation", "no-bc"):
        fail(f"--variant must be proposed, proposed-literal, ablation or no-bc, got {variant!r}")
    if force_model is not None and not force_model.exists():
        fail(f"force model {force_model} does not exist")
    try:
        tc = TrainConfig(pretrain_iters=pretrain_iters, task_episodes=task_episodes, seed=seed)
    except ValueError as exc:
        fail(str(exc))
    seed_everything(seed)
    torch.set_num_threads(1)
    from myocollab.rig import Rig

    base = load_rig(rig_file)
    rig = (base if base is not None else Rig()).with_participant(seed=participant)
    fsf = _force_source_factory(force_model, rig)
    with console.status("simulating demonstrations and skill criteria"):
        setup = prepare_participant(participant, force_source_factory=fsf, arm=rig.participant.arm, rig=rig)
    cfg = actor_critic_config(variant, BuildContext(setup.samples, setup.env_factory, BUDGETS["quick"], seed,
                                                    reward=setup.reward, rig=setup.rig))
    console.print(
        f"participant {participant}, force path: {setup.force_path_label}; "
        f"fuzzy maxima F={cfg.force_max_n:.2f} N, dF={cfg.dforce_max_n:.3f} N/cycle; replay: "
        f"{'partitioned (fuzzy)' if cfg.fuzzy_replay else 'single buffer (ablation)'}; variant {variant}, "
        f"warm start {cfg.bc_epochs} epochs, reward {cfg.reward.name}"
    )
    with _progress() as progress:
        try:
            res = train_imitation_ac(setup.env_factory, cfg, tc, out_dir=out, resume=resume, progress=progress,
                                     demos=setup.samples)
        except ValueError as exc:
            fail(str(exc))
    png = plot_reward_curves(curves_to_json(res.curves, tc), out / "figure12.png",
                             title=f"participant {participant}, {setup.force_path_label}")
    c = res.curves
    tail = c.task_mean_reward[-5:] if c.task_mean_reward else []
    console.print(f"model: {out / 'model'}  curves: {out / 'curves.json'}  figure: {png}")
    console.print(
        f"wall: pre-training {c.wall_s['pretrain']:.1f} s, task {c.wall_s['task']:.1f} s; "
        f"last task episodes mean reward {[round(x, 2) for x in tail]}, successes {sum(c.task_success)}/{len(c.task_success)}"
    )


@app.command("plot")
def plot(run: Path = typer.Option(..., "--run", help="A folder written by `myocollab control train`.")) -> None:
    """Redraw Figure 12 from RUN/curves.json."""
    from myocollab.report.control import plot_reward_curves

    curves = run / "curves.json"
    if not curves.is_file():
        fail(f"{curves} not found")
    console.print(str(plot_reward_curves(curves, run / "figure12.png")))


@assembly_app.command("compare")
def compare(
    out: Path = typer.Option(..., "--out", help="Output folder."),
    trials: int = typer.Option(30, "--trials", help="Evaluation trials per controller."),
    participants: str = typer.Option(
        "1", "--participants",
        help="1: Table 4; N > 1: also Table 5 for participants 1..N; a comma-separated list of participant seeds "
             "(e.g. 4,5,6, or 4, for one) runs those (participant 1, if listed, is Table 4).",
    ),
    train_budget: str = typer.Option("quick", "--train-budget", help="smoke | quick | full."),
    controllers: str | None = typer.Option(
        None, "--controllers",
        help="Comma-separated subset of GPRIL, ADC, proposed, proposed-literal, ablation, no-bc, SAC, bc-only, run "
             "for every participant. Default: GPRIL,ADC,proposed,proposed-literal,ablation,no-bc,SAC for "
             "participant 1 (Table 4), proposed,ADC for the others (Table 5).",
    ),
    reward_window: str = typer.Option(
        "cumulative", "--reward-window",
        help="Span of Eq. 12/15 in the training reward: 'cumulative' (the trial so far, the paper reading) or cycles.",
    ),
    reward_per_axis: bool = typer.Option(False, "--reward-per-axis", help="Each axis against its own criteria (default: axes averaged)."),
    seed: int = typer.Option(0, "--seed", help="Training seed."),
    force_models: list[Path] = typer.Option(
        [], "--force-model",
        help="A calibrated force model folder per participant (repeat, in participant order): controllers are "
             "then trained and evaluated on the estimated-force path (EMG -> model -> force). Several folders "
             "joined by commas (A,B,C) are a seed ensemble: their estimates are averaged every cycle (a "
             "deviation, docs/assembly.md). Default: true force + sensor noise.",
    ),
    force_path: str | None = typer.Option(
        None, "--force-path",
        help="true (true force + sensor noise) or estimated (EMG -> calibrated force model -> force). With "
             "'estimated' and no --force-model, each participant is first calibrated at the workstation "
             "(--calibration-s of the workstation protocol, AGA-TGNN; models in OUT/calibration/participant_N).",
    ),
    train_force_path: str | None = typer.Option(
        None, "--train-force-path",
        help="The force path the learned controllers are trained on: true or estimated. Default: the --force-path "
             "(the paper). 'true' with --force-path estimated is a deviation (docs/assembly.md): train on the true "
             "force + sensor noise, evaluate on the estimate; with --deadband-in-training it trains through the "
             "deadband on the true force. 'estimated' needs --force-path estimated.",
    ),
    arm: str | None = typer.Option(None, "--arm", help=f"Participant arm backend: {ARM_NAMES_HELP}. Default: the rig's (light)."),
    calibration_s: float = typer.Option(600.0, "--calibration-s", help="Length of each calibration session, s."),
    calibration_seeds: int = typer.Option(
        1, "--calibration-seeds",
        help="With --force-path estimated and no --force-model: train AGA-TGNN with seeds 0..K-1 on each "
             "calibration session and put their ensemble in the loop (estimates averaged; a deviation, "
             "docs/assembly.md; K trainings). Default 1: one model (the paper).",
    ),
    rehearsal_trials: int = typer.Option(
        0, "--rehearsal-trials",
        help="With --force-path estimated and no --force-model: after each calibration session the participant "
             "also does N assembly trials with the reference follower on the true-force path, and the model is "
             "trained on both (a deviation, docs/force.md; episode seeds 3 000 000 + i). Default 0: the session only.",
    ),
    calibration_protocol: str = typer.Option(
        "workstation", "--calibration-protocol",
        help="workstation (issue 12), workstation-insertion (plus insertion pushes at the hole; docs/force.md) "
             "or free_guiding.",
    ),
    descent_deadband: float = typer.Option(
        0.0, "--descent-deadband",
        help="A deviation (docs/assembly.md): evaluate every controller seeing the force through a soft lateral "
             "deadband of this radius, N, during downward pushes (control.deadband). 0: off (the paper).",
    ),
    deadband_down: float = typer.Option(
        DEADBAND_DOWN_N, "--deadband-down",
        help="The descent deadband's onset: it starts at a downward force of this many N and is full at twice "
             "it (DescentDeadband.down_n; default 4, the value of the first measurements).",
    ),
    deadband_in_training: bool = typer.Option(
        False, "--deadband-in-training",
        help="A further deviation (needs --descent-deadband): the learned controllers are also trained seeing "
             "the force through the deadband, as they see it at evaluation. Default: off (evaluation only).",
    ),
    force_lowpass: float = typer.Option(
        0.0, "--force-lowpass",
        help="A deviation (docs/assembly.md): evaluate every controller seeing the force through a causal "
             "first-order low-pass of this time constant, s (control.lowpass; before the deadband). 0: off (the paper).",
    ),
    force_lowpass_axes: str = typer.Option("xyz", "--force-lowpass-axes", help="Axes the low-pass filters: xyz or xy."),
    lowpass_in_training: bool = typer.Option(
        False, "--lowpass-in-training",
        help="A further deviation (needs --force-lowpass): the learned controllers are also trained seeing the "
             "force through the low-pass. Default: off (evaluation only).",
    ),
    policy_damping: float = typer.Option(
        0.0, "--policy-damping",
        help="A deviation (docs/results/force_estimated_path.md): evaluate the proposed controller with this multiple "
             "of ADC's derivative term (Eq. 28's k_d dF/dt, ADC fitted to the same demonstrations) added to its "
             "command (control.damping). 0: off (the paper).",
    ),
    eval_workers: int = typer.Option(
        1, "--eval-workers", min=1,
        help="Processes evaluating each controller's trials (results equal the serial ones; 2 on a 2-core machine).",
    ),
    rig_file: Path | None = typer.Option(None, "--rig", help=RIG_HELP),
    criteria_file: Path | None = typer.Option(
        None, "--criteria", help="Skill criteria JSON (`skill extract`) to reward and score with; needs --demos."),
    demos_file: Path | None = typer.Option(
        None, "--demos", help="The demonstrations those criteria came from (warm starts); needs --criteria."),
) -> None:
    """Train every controller and evaluate all on the same seeded trials (Table 4, Figure 13).

    With ``--force-model`` once per participant, each participant's calibrated force model is in the
    loop (``myocollab simulate participant`` + ``myocollab force train`` calibrate one; ``myocollab
    demo --force-path estimated`` does it all).
    """
    import torch

    from myocollab.experiments.assembly_compare import (
        BUDGETS,
        CONTROLLER_ORDER,
        TABLE5_CONTROLLERS,
        run_assembly_compare,
    )

    if controllers is None:
        names, table5_names = list(TABLE4_DEFAULT), list(TABLE5_CONTROLLERS)
    else:
        names = [c.strip() for c in controllers.split(",") if c.strip()]
        table5_names = names
        if not names:
            fail("--controllers: no controller named")
    bad = [n for n in names if n not in CONTROLLER_ORDER]
    if bad:
        fail(f"--controllers: unknown {bad}; choose from {list(CONTROLLER_ORDER)}")
    if train_budget not in BUDGETS:
        fail(f"--train-budget must be one of {sorted(BUDGETS)}, got {train_budget!r}")
    plist, participants_arg = _parse_participants(participants)
    from myocollab.skill.reward import RewardReading

    try:
        reading = RewardReading.parse(reward_window, reward_per_axis)
    except ValueError as e:
        fail(f"--reward-window: {e}")
    if trials < 1:
        fail(f"--trials must be >= 1, got {trials}")
    path = force_path if force_path is not None else ("estimated" if force_models else "true")
    if path not in ("true", "estimated"):
        fail(f"--force-path must be 'true' or 'estimated', got {force_path!r}")
    if train_force_path is not None and train_force_path not in ("true", "estimated"):
        fail(f"--train-force-path must be 'true' or 'estimated', got {train_force_path!r}")
    if train_force_path == "estimated" and path != "estimated":
        fail("--train-force-path estimated trains on the EMG-estimated force: it needs --force-path estimated "
             "(or --force-model)")
    if calibration_seeds < 1:
        fail(f"--calibration-seeds must be >= 1, got {calibration_seeds}")
    if calibration_seeds > 1 and (path != "estimated" or force_models):
        fail("--calibration-seeds K trains the ensemble of each calibration: it needs --force-path estimated "
             "without --force-model (give an ensemble there as --force-model A,B,C)")
    if rehearsal_trials < 0:
        fail(f"--rehearsal-trials must be >= 0, got {rehearsal_trials}")
    if rehearsal_trials and (path != "estimated" or force_models):
        fail("--rehearsal-trials N is part of the calibration: it needs --force-path estimated without --force-model")
    if path == "true" and force_models:
        fail("--force-model puts a force model in the loop: it needs --force-path estimated (or no --force-path)")
    from myocollab.experiments.calibration import CALIBRATION_PROTOCOLS, calibration_record

    if calibration_protocol not in CALIBRATION_PROTOCOLS:
        fail(f"--calibration-protocol must be one of {list(CALIBRATION_PROTOCOLS)}, got {calibration_protocol!r}")
    from myocollab.control.deadband import DescentDeadband

    deadband = None
    if descent_deadband != 0:
        try:
            deadband = DescentDeadband(descent_deadband, down_n=deadband_down)
        except ValueError as exc:
            fail(f"--descent-deadband / --deadband-down: {exc}")
    if deadband_down != DEADBAND_DOWN_N and deadband is None:
        fail("--deadband-down sets the descent deadband's onset: it needs --descent-deadband N (N > 0)")
    if deadband_in_training and deadband is None:
        fail("--deadband-in-training trains through the descent deadband: it needs --descent-deadband N (N > 0)")
    from myocollab.control.damping import is_damping_scale

    if policy_damping != 0 and not is_damping_scale(policy_damping):
        fail(f"--policy-damping must be a finite number > 0 (or 0: off), got {policy_damping}")
    if lowpass_in_training and force_lowpass == 0:
        fail("--lowpass-in-training trains through the force low-pass: it needs --force-lowpass TAU (TAU > 0)")
    from myocollab.rig import Rig, RigMismatch
    from myocollab.sim.participant import available_arms

    rig = load_rig(rig_file)
    if rig is not None and arm is not None and arm != rig.participant.arm:
        fail(f"--arm {arm} disagrees with the rig's arm {rig.participant.arm!r} ({rig_file})")
    arm = arm if arm is not None else (rig.participant.arm if rig is not None else "light")
    rig = rig if rig is not None else Rig.build(arm=arm)
    if arm not in available_arms():
        fail(f"--arm {arm}: unknown backend; available: {', '.join(available_arms())}")
    from myocollab.control.lowpass import ForceLowPass

    lowpass = None
    if force_lowpass != 0:
        try:
            lowpass = ForceLowPass(force_lowpass, cycle_s=rig.timing.control_cycle_s, axes=force_lowpass_axes)
        except ValueError as exc:
            fail(f"--force-lowpass / --force-lowpass-axes: {exc}")
    demos = criteria = None
    if (criteria_file is None) != (demos_file is None):
        fail("--criteria and --demos go together (the criteria of those demonstrations)")
    if criteria_file is not None and demos_file is not None:
        from myocollab.cli.skill import _read_demos
        from myocollab.skill.criteria import load_criteria

        try:
            criteria = load_criteria(criteria_file, rig=rig)
        except (OSError, ValueError) as exc:
            fail(f"--criteria {criteria_file}: {exc}")
        demos = _read_demos(demos_file)
    factories = None
    if force_models:
        if len(force_models) != len(plist):
            fail(f"--force-model: give one model per participant ({len(plist)}: {plist}), got {len(force_models)}")
        factories = [_force_source_factory(p, rig) for p in force_models]
    seed_everything(seed)
    torch.set_num_threads(1)
    calibration = None  # the calibration's non-default options (or the saved models), for the results' protocol
    if force_models:
        calibration = calibration_record(force_models={p: _model_members(m) for p, m in zip(plist, force_models,
                                                                                             strict=True)})
    if path == "estimated" and factories is None:
        import warnings

        from myocollab.experiments.calibration import calibrate_participant
        from myocollab.experiments.force_ensemble import fit_seed_members
        from myocollab.force.ensemble import ensemble_factory

        if not calibration_s > 0:
            fail(f"--calibration-s must be > 0, got {calibration_s}")
        calibration = calibration_record(seconds=calibration_s, protocol=calibration_protocol, seeds=calibration_seeds,
                                         rehearsal_trials=rehearsal_trials)
        factories = []
        for p in plist:
            with console.status(f"calibrating participant {p} ({arm}): {calibration_s:g} s {calibration_protocol} session, AGA-TGNN"):
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    cal = calibrate_participant(p, out / "calibration" / f"participant_{p}", arm=arm, seconds=calibration_s,
                                                protocol=calibration_protocol, rehearsal_trials=rehearsal_trials)
            for w in caught:
                console.print(f"[yellow]warning:[/] {w.message}", highlight=False, soft_wrap=True)
            cov = cal.coverage["angles"]["outside_any"]
            if cal.rehearsal_trials:
                console.print(f"participant {p}: {cal.rehearsal_trials} rehearsal trials ({cal.rehearsal_s:.0f} s) "
                              "recorded and trained on beside the session")
            console.print(f"participant {p}: calibrated in {cal.simulate_s:.0f} s + {cal.train_s:.0f} s of training; "
                          f"{100 * cov:.1f} % of the task's postures outside the calibrated range; model {cal.model_dir}")
            members = [cal.model_dir]
            if calibration_seeds > 1:
                on = "session and rehearsal" if cal.rehearsal_trials else "session"
                with console.status(f"participant {p}: training seeds 1..{calibration_seeds - 1} on the same {on}"):
                    more, secs = fit_seed_members(cal.model_dir, cal.data_files, range(1, calibration_seeds),
                                                  cal.model_dir.parent)
                members += more
                console.print(f"participant {p}: ensemble of {len(members)} seeds; the further trainings took "
                              f"{', '.join(f'{x:.0f}' for x in secs)} s")
            factories.append(ensemble_factory(members, fs_hz=rig.timing.emg_fs_hz))
    with _progress() as progress:
        try:
            result = run_assembly_compare(out, trials=trials, participants=participants_arg, budget=train_budget,
                                          seed=seed, include=names, table5_controllers=table5_names, progress=progress,
                                          force_source_factories=factories, reward=reading, arm=arm, rig=rig,
                                          demos=demos, criteria=criteria, eval_workers=eval_workers,
                                          descent_deadband=deadband, deadband_in_training=deadband_in_training,
                                          force_lowpass=lowpass, lowpass_in_training=lowpass_in_training,
                                          calibration=calibration, train_force_path=train_force_path,
                                          policy_damping=policy_damping if policy_damping != 0 else None)
        except RigMismatch as exc:
            fail(str(exc))
    from rich.markdown import Markdown

    console.print(Markdown((out / "assembly_compare.md").read_text()))
    console.print(f"written: {out / 'assembly_compare.json'}, .csv, .md, figure13.png; wall {result['wall_seconds']:.0f} s")


@assembly_app.command("reward-probe")
def reward_probe_cmd(
    checkpoint: Path | None = typer.Option(None, "--checkpoint", help="Also probe a trained controller (model folder)."),
    participant: int = typer.Option(1, "--participant", help="Simulated participant seed."),
    seed: int = typer.Option(123, "--seed", help="Episode seed."),
    gains: str = typer.Option("0.5,1,2,5,10", "--gains", help="Proportional gains to scan, mm/s per N."),
    noise: str = typer.Option("0,0.05,0.1,0.3", "--noise", help="Command noise levels (units of v_max, every axis)."),
    out: Path | None = typer.Option(None, "--out", help="Write the tables (Markdown, with the command) and OUT.json."),
) -> None:
    """Mean expert reward that fixed policies earn, per noise level and reward reading (what does Eq. 18 pay for?)."""
    import shlex
    import sys

    from myocollab.experiments.reward_probe import probe_controllers, probe_markdown, reward_probe

    if checkpoint is not None and not (checkpoint / "model.pt").is_file():
        fail(f"{checkpoint} holds no model.pt")
    try:
        gain_list = [float(g) for g in gains.split(",") if g.strip()]
        noise_list = [float(n) for n in noise.split(",") if n.strip()]
    except ValueError as e:
        fail(f"--gains/--noise must be comma-separated numbers: {e}")
    if not gain_list or not noise_list or any(n < 0 for n in noise_list):
        fail("--gains and --noise need at least one value each; noise levels must be >= 0")
    with console.status("probing the reward with fixed policies ..."):
        rows = reward_probe(probe_controllers(checkpoint, gain_list), participant_seed=participant, seed=seed,
                            noise_levels=noise_list)
    command = "myocollab " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    md = probe_markdown(rows, command)
    from rich.markdown import Markdown

    console.print(Markdown(md))
    if out is not None:
        from myocollab.atomic import write_json_atomic, write_text_atomic

        write_text_atomic(out, md)
        write_json_atomic(out.with_suffix(".json"), {"command": command, "rows": rows})
        console.print(f"written: {out}, {out.with_suffix('.json')}")

"""Every comparison controller built one way: a registry of named specs and training budgets.

A :class:`ControllerSpec` names a controller and knows how to build it from a
:class:`BuildContext` (the participant's demonstrations, the training world, the budget, the
seed). ``assembly compare``, ``control train``, the demo and the benchmarks all call
:func:`build_controller`, so a row of Table 4 means the same controller wherever it appears.

Rows (Table 4 order, :data:`CONTROLLER_ORDER`):

=====================  ==========================================================================
``GPRIL``              multi-model GP regression of the follower's speed on the leader's force
``ADC``                adaptive admittance control (Eq. 28), gains from the demonstrations
``proposed``           imitation actor-critic with fuzzy replay, our documented deviations
``proposed-literal``   the same learner exactly as Eq. 19-27 write it (:meth:`ACConfig.paper_literal`)
``ablation``           ``proposed`` with a single replay buffer (the paper's ablation model)
``no-bc``              ``proposed`` without behaviour cloning (no warm start, no BC term)
``SAC``                stable-baselines3 SAC on the same reward, the same warm start, the same steps
``bc-only``            the ``proposed`` actor after its warm start alone (no RL): what the RL adds
=====================  ==========================================================================
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from myocollab.config import V_MAX_M_S
from myocollab.control.actor_critic import ACConfig
from myocollab.control.baselines import AdaptiveAdmittanceController, GPRILController
from myocollab.control.demo_data import DemoSamples
from myocollab.control.fuzzy import FuzzySubMotionClassifier
from myocollab.interfaces import EnvFactory
from myocollab.rig import Rig
from myocollab.skill.reward import PAPER_READING, RewardReading

__all__ = ["BUDGETS", "CONTROLLERS", "CONTROLLER_ORDER", "BuildContext", "Budget", "ControllerSpec", "build_controller"]


@dataclass(frozen=True)
class Budget:
    """Training budget of the learned controllers.

    Attributes
    ----------
    pretrain_iters : int
        Pre-training environment steps (X only) of the actor-critic rows.
    task_episodes : int
        Task-training episodes of the actor-critic rows.
    sac_steps : int
        SAC environment steps: about the actor-critic rows' total steps (pre-training plus
        ~450 steps per task episode), so the table compares learners, not budgets.
    gpril_samples_per_model : int
        Demonstration samples per GP (GPRIL).
    """

    pretrain_iters: int
    task_episodes: int
    sac_steps: int
    gpril_samples_per_model: int


#: ``smoke``: seconds, for tests; ``quick``: CI and the quick demo (both phases <= 2 min on 2 cores);
#: ``full``: the paper's ~2000 pre-training iterations and task training to a plateau (<= 10 min).
BUDGETS: dict[str, Budget] = {
    "smoke": Budget(pretrain_iters=60, task_episodes=1, sac_steps=300, gpril_samples_per_model=60),
    "quick": Budget(pretrain_iters=1500, task_episodes=6, sac_steps=4200, gpril_samples_per_model=200),
    "full": Budget(pretrain_iters=2000, task_episodes=40, sac_steps=20000, gpril_samples_per_model=400),
}


@dataclass(frozen=True)
class BuildContext:
    """What a controller is built from.

    Attributes
    ----------
    samples : DemoSamples
        The participant's leader-follower demonstrations at the control cycle (every data-derived
        constant and every warm start comes from these).
    env_factory : EnvFactory
        The training world (same reward reading as ``reward``).
    budget : Budget
    seed : int
        Training seed.
    out_dir : Path or None
        Where a learned controller writes its checkpoints and curves (``train_<name>/``).
    progress : rich.progress.Progress or None
    reward : RewardReading
        The expert reward's reading in ``env_factory``'s world.
    rig : myocollab.rig.Rig or None
        The rig of ``env_factory``'s world: the learners' cycle and speed limit and the
        baselines' velocity clamp come from it (None: the defaults of ``myocollab.config``).
    """

    samples: DemoSamples
    env_factory: EnvFactory
    budget: Budget
    seed: int = 0
    out_dir: Path | None = None
    progress: Any = None
    reward: RewardReading = PAPER_READING
    rig: Rig | None = None

    @property
    def v_max_m_s(self) -> float:
        """The velocity limit of the world (the rig's, else ``config.V_MAX_M_S``)."""
        return self.rig.limits.v_max_m_s if self.rig is not None else V_MAX_M_S

    def classifier(self) -> FuzzySubMotionClassifier:
        """The fuzzy classifier with the demonstrations' preset maxima."""
        return FuzzySubMotionClassifier.from_forces(*self.samples.pooled()[:2])


@dataclass(frozen=True)
class ControllerSpec:
    """A named comparison controller.

    Attributes
    ----------
    name : str
        Key in results and on the command line.
    label : str
        Column heading in the tables.
    build : callable
        ``build(ctx) -> (controller, info)``; ``info`` is JSON-ready (constants, curves).
    learned : bool
        Trained in the environment (budget-dependent) rather than fitted to the demonstrations.
    """

    name: str
    label: str
    build: Callable[[BuildContext], tuple[Any, dict[str, Any]]]
    learned: bool


def actor_critic_config(name: str, ctx: BuildContext) -> ACConfig:
    """The :class:`ACConfig` of an actor-critic row (force scales from the demonstrations)."""
    from myocollab.control.train import ac_config_from_demos

    base = ac_config_from_demos(ctx.samples, reward=ctx.reward)
    if ctx.rig is not None:  # the learner scales and checks with the world's cycle and speed limit
        base = replace(base, cycle_s=ctx.rig.timing.control_cycle_s, v_max_m_s=ctx.rig.limits.v_max_m_s)
    variants = {
        "proposed": base,
        "proposed-literal": ACConfig.paper_literal(
            force_max_n=base.force_max_n, dforce_max_n=base.dforce_max_n, reward=ctx.reward,
            cycle_s=base.cycle_s, v_max_m_s=base.v_max_m_s,
        ),
        "ablation": replace(base, fuzzy_replay=False),
        "no-bc": replace(base, bc_epochs=0, bc_coef=0.0),
    }
    if name not in variants:
        raise ValueError(f"{name!r} is not an actor-critic row; choose from {sorted(variants)}")
    return variants[name]


def _build_actor_critic(
    name: str, variant: str | None = None, rl: bool = True
) -> Callable[[BuildContext], tuple[Any, dict[str, Any]]]:
    """Builder of the row ``name``: the actor-critic ``variant`` (default: ``name``), with or without RL."""

    def build(ctx: BuildContext) -> tuple[Any, dict[str, Any]]:
        from myocollab.control.train import TrainConfig, curves_to_json, train_imitation_ac

        cfg = actor_critic_config(variant or name, ctx)
        b = ctx.budget
        tc = TrainConfig(pretrain_iters=b.pretrain_iters if rl else 0, task_episodes=b.task_episodes if rl else 0, seed=ctx.seed)
        sub = ctx.out_dir / f"train_{name}" if ctx.out_dir is not None else None
        res = train_imitation_ac(ctx.env_factory, cfg, tc, out_dir=sub, progress=ctx.progress, demos=ctx.samples)
        return res.controller(name), {"ac_config": cfg.to_json(), "curves": curves_to_json(res.curves, tc)}

    return build


def _build_adc(ctx: BuildContext) -> tuple[Any, dict[str, Any]]:
    adc = AdaptiveAdmittanceController.from_demonstrations(ctx.samples, v_max_m_s=ctx.v_max_m_s)
    return adc, {"constants": adc.to_json()}


def _build_gpril(ctx: BuildContext) -> tuple[Any, dict[str, Any]]:
    gp = GPRILController(max_samples_per_model=ctx.budget.gpril_samples_per_model, random_state=ctx.seed)
    gp.fit(ctx.samples, ctx.classifier())
    return gp, {"samples_per_sub_motion": gp.n_samples_.tolist()}


def _build_sac(ctx: BuildContext) -> tuple[Any, dict[str, Any]]:
    from myocollab.control.train import train_sac

    clf = ctx.classifier()
    sub = ctx.out_dir / "train_SAC" if ctx.out_dir is not None else None
    warm = ACConfig().bc_epochs
    ctl = train_sac(ctx.env_factory, clf.force_max_n, clf.dforce_max_n, total_steps=ctx.budget.sac_steps,
                    seed=ctx.seed, out_dir=sub, demos=ctx.samples, bc_epochs=warm)
    return ctl, {"total_steps": ctx.budget.sac_steps, "bc_epochs": warm}


CONTROLLERS: dict[str, ControllerSpec] = {
    s.name: s
    for s in (
        ControllerSpec("GPRIL", "GPRIL", _build_gpril, learned=False),
        ControllerSpec("ADC", "ADC", _build_adc, learned=False),
        ControllerSpec("proposed", "proposed", _build_actor_critic("proposed"), learned=True),
        ControllerSpec("proposed-literal", "proposed (paper-literal)", _build_actor_critic("proposed-literal"), learned=True),
        ControllerSpec("ablation", "ablation (single buffer)", _build_actor_critic("ablation"), learned=True),
        ControllerSpec("no-bc", "proposed, no behaviour cloning", _build_actor_critic("no-bc"), learned=True),
        ControllerSpec("SAC", "SAC", _build_sac, learned=True),
        ControllerSpec("bc-only", "behaviour cloning only", _build_actor_critic("bc-only", "proposed", rl=False), learned=False),
    )
}
#: Table 4 column order.
CONTROLLER_ORDER: tuple[str, ...] = tuple(CONTROLLERS)


def build_controller(name: str, ctx: BuildContext) -> tuple[Any, dict[str, Any]]:
    """Build (fit or train) the controller ``name``; ``info`` gains ``fit_seconds``.

    Raises
    ------
    ValueError
        An unknown name (the known ones are listed).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose from {list(CONTROLLER_ORDER)}")
    t0 = time.perf_counter()
    ctl, info = CONTROLLERS[name].build(ctx)
    info["fit_seconds"] = time.perf_counter() - t0
    return ctl, info

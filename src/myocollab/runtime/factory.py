"""Builds the loop's parts from a :class:`~myocollab.runtime.config.RuntimeConfig`.

The force estimator, controller, classifier and robot are the offline objects of their owning
packages (``force``, ``control``, ``sim``), imported here lazily so that the runtime imports
without them and the error says which package or file is missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.interfaces import Controller, ForceSource, Robot
from myocollab.runtime.clock import Clock
from myocollab.runtime.config import ControllerConfig, ForceConfig, RobotConfig, RuntimeConfig
from myocollab.runtime.loop import Classifier


class ZeroController:
    """Always commands rest (checking streams and latency without moving anything)."""

    name = "zero"

    def reset(self) -> None:
        """Stateless."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        return np.zeros(3)


class NullForceSource:
    """A ForceSource that always reports zero (used with a force stream, where it is bypassed)."""

    def reset(self) -> None:
        """Stateless."""

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        return np.zeros(3)


@dataclass
class Pipeline:
    """The computational parts of a loop (what replay rebuilds)."""

    force_source: ForceSource
    controller: Controller
    classifier: Classifier | None
    description: dict[str, Any]


def build_force_source(cfg: ForceConfig, model_path: str | None = None) -> ForceSource:
    """The streaming force estimator for ``cfg`` (``kind == "model"``), else a bypassed placeholder.

    ``model_path`` (default ``cfg.model_path``) names one saved model, run by
    :class:`~myocollab.force.streaming.StreamingForceEstimator`, or several joined by commas
    (``"A,B,C"``): a seed ensemble, :class:`~myocollab.force.ensemble.MeanForceSource` over one
    ``StreamingForceEstimator`` per model (loaded and checked for one input spec by
    :func:`~myocollab.force.ensemble.load_members`), whose estimate is the mean of the members'.
    With ``cfg.session_gains`` the estimator (the whole ensemble: one gain per EMG channel, applied
    to the EMG every member reads) is wrapped in
    :class:`~myocollab.runtime.reference.ReferencedForceSource` (session re-reference).

    Raises
    ------
    FileNotFoundError
        When a model path does not exist (named, with ``force.model_path``).
    ValueError
        When ``model_path`` has an empty member, the members' input specs differ, or
        ``cfg.session_gains`` does not have one gain per EMG channel of the model.
    """
    if cfg.kind != "model" and not model_path:
        return NullForceSource()
    if model_path:
        from dataclasses import replace

        cfg = replace(cfg, kind="model", model_path=model_path)  # validated as the config's field
    paths = cfg.model_paths
    for i, p in enumerate(paths):
        if not Path(p).exists():
            member = f", member {i + 1} of {len(paths)}" if len(paths) > 1 else ""
            raise FileNotFoundError(f"force model not found: {p} (force.model_path{member})")
    from myocollab.force.ensemble import MeanForceSource, load_members
    from myocollab.force.streaming import StreamingForceEstimator

    members = [StreamingForceEstimator(m) for m in load_members([Path(p) for p in paths], what="force.model_path")]
    est: ForceSource = members[0] if len(members) == 1 else MeanForceSource(members)
    if cfg.session_gains:
        from myocollab.runtime.reference import ReferencedForceSource

        # an ensemble: its members' channel count (one spec, checked by load_members)
        return ReferencedForceSource(est, cfg.session_gains, n_channels=members[0].model.spec_.n_channels)
    return est


def force_models(source: Any) -> list[Any]:
    """The fitted force models behind ``source``, in order: ``[model]`` for one streaming estimator,
    every member's for a seed ensemble (:class:`~myocollab.force.ensemble.MeanForceSource`), seen
    through :class:`~myocollab.runtime.reference.ReferencedForceSource`; ``[]`` when there is none
    (a force stream, a stand-in)."""
    inner = getattr(source, "inner", None)
    if inner is not None:  # ReferencedForceSource
        return force_models(inner)
    model = getattr(source, "model", None)
    if model is not None:
        return [model]
    if hasattr(source, "sources"):
        from myocollab.force.ensemble import MeanForceSource

        if isinstance(source, MeanForceSource):
            return [m for s in source.sources for m in force_models(s)]
    return []


def build_adc(cfg: ControllerConfig, cycle_s: float, v_max_m_s: float) -> Any:
    """The :class:`~myocollab.control.baselines.AdaptiveAdmittanceController` of ``cfg``'s ``adc_*``
    constants (the ``"adc"`` kind, and the source of ``k_d(F)`` for ``policy_damping``)."""
    from myocollab.control.baselines import AdaptiveAdmittanceController

    return AdaptiveAdmittanceController(
        cfg.adc_kp_min_mm_s_n,
        cfg.adc_kp_max_mm_s_n,
        cfg.adc_f_min_n,
        cfg.adc_f_max_n,
        cycle_s=cycle_s,
        v_max_m_s=v_max_m_s,
    )


def build_controller(cfg: ControllerConfig, cycle_s: float, v_max_m_s: float) -> tuple[Controller, Classifier]:
    """Controller and the fuzzy sub-motion classifier that goes with it.

    The estimated-path deviations that are on wrap the controller through
    :func:`myocollab.control.wrappers.wrap_controller`, the one order ``assembly compare`` uses too:
    ``policy_damping`` S first, then the descent deadband outside it, i.e.
    ``DeadbandController(DampedController(inner, adc, S), DescentDeadband(descent_deadband_n,
    deadband_down_n))``; with both off (the default) it is the inner controller itself. The wrappers forward unknown attributes (``warm_up``, ``agent``,
    ``nonfinite_commands_``) to the inner controller. The classifier is the inner controller's
    and sees the loop's force, not the deadband's.
    """
    from myocollab.control.fuzzy import FuzzySubMotionClassifier

    ctrl: Any
    if cfg.kind == "zero":
        ctrl, classify = ZeroController(), FuzzySubMotionClassifier(cfg.force_max_n, cfg.dforce_max_n).classify
    elif cfg.kind == "adc":
        ctrl, classify = build_adc(cfg, cycle_s, v_max_m_s), FuzzySubMotionClassifier(cfg.force_max_n, cfg.dforce_max_n).classify
    else:  # actor_critic
        path = Path(cfg.path)
        if not path.is_dir():
            raise FileNotFoundError(f"actor-critic checkpoint folder not found: {path} (controller.path)")
        from myocollab.control.actor_critic import ImitationACController

        ctrl = ImitationACController.load(path)
        classify = ctrl.agent.classifier.classify
    if cfg.policy_damping or cfg.descent_deadband_n:  # ControllerConfig allows the damping for actor_critic only
        from myocollab.control.deadband import DescentDeadband
        from myocollab.control.wrappers import wrap_controller

        deadband = DescentDeadband(cfg.descent_deadband_n, down_n=cfg.deadband_down_n) if cfg.descent_deadband_n else None
        damping = (build_adc(cfg, cycle_s, v_max_m_s), cfg.policy_damping) if cfg.policy_damping else None
        ctrl = wrap_controller(ctrl, deadband, None, damping)
    return ctrl, classify


def build_pipeline(cfg: RuntimeConfig, model_path: str | None = None, controller_path: str | None = None) -> Pipeline:
    """Force source, controller and classifier for ``cfg`` (paths may be overridden)."""
    ccfg = cfg.controller
    if controller_path:
        from dataclasses import replace

        ccfg = replace(ccfg, kind="actor_critic", path=controller_path)
    force = build_force_source(cfg.force, model_path)
    ctrl, classifier = build_controller(ccfg, cfg.cycle_s, cfg.safety.v_max_m_s)
    return Pipeline(
        force_source=force,
        controller=ctrl,
        classifier=classifier if ccfg.classify_submotion else None,
        description={
            "force": cfg.force.kind if not model_path else "model",
            "force_model": model_path or cfg.force.model_path,
            "controller": ccfg.kind,
            "controller_path": ccfg.path,
            "descent_deadband_n": ccfg.descent_deadband_n,
            "deadband_down_n": ccfg.deadband_down_n,
            "policy_damping": ccfg.policy_damping,
        },
    )


def build_robot(cfg: RobotConfig, clock: Clock, rig: Any = None) -> Robot:
    """The robot named by ``cfg.kind``; the simulated one steps the ``rig``'s cycle per command.

    ``rig`` (a :class:`myocollab.rig.Rig`, default the built-in one) sets the MuJoCo robot's
    physics step, control cycle and limits, so each command advances one cycle of the loop.
    """
    if cfg.kind == "mujoco":
        from myocollab.rig import Rig
        from myocollab.runtime.robot import SteppedSimRobot
        from myocollab.sim.assembly.config import AssemblyConfig
        from myocollab.sim.assembly.robot import MujocoRobot

        return SteppedSimRobot(MujocoRobot(config=AssemblyConfig.from_rig(rig if rig is not None else Rig())))
    from myocollab.runtime.robot import KinematicRobot

    return KinematicRobot(clock)

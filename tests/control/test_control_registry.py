"""The controller registry: every row builds the same way; unknown names are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from myocollab.control.actor_critic import ACConfig
from myocollab.control.baselines import AdaptiveAdmittanceController, GPRILController
from myocollab.control.registry import (
    BUDGETS,
    CONTROLLER_ORDER,
    CONTROLLERS,
    BuildContext,
    actor_critic_config,
    build_controller,
)
from myocollab.skill.reward import SLIDING20_READING

torch.set_num_threads(1)


def _ctx(demo_samples, toy_env_factory, tmp_path: Path | None = None, reward=None):  # type: ignore[no-untyped-def]
    kw = {} if reward is None else {"reward": reward}
    return BuildContext(demo_samples, toy_env_factory, BUDGETS["smoke"], seed=0, out_dir=tmp_path, **kw)


@pytest.fixture
def demo_samples():  # type: ignore[no-untyped-def]
    from myocollab.control.demo_data import DemoSamples

    rng = np.random.default_rng(3)
    f = rng.uniform(-12, 12, (600, 3))
    return DemoSamples(f, np.vstack([np.zeros((1, 3)), np.diff(f, axis=0)]), np.clip(0.002 * f, -0.02, 0.02),
                       np.repeat(np.arange(3), 200), 0.05)


def test_table4_order_and_labels() -> None:
    assert CONTROLLER_ORDER == ("GPRIL", "ADC", "proposed", "proposed-literal", "ablation", "no-bc", "SAC", "bc-only")
    assert CONTROLLERS["proposed-literal"].label == "proposed (paper-literal)"
    assert [n for n in CONTROLLER_ORDER if CONTROLLERS[n].learned] == [
        "proposed", "proposed-literal", "ablation", "no-bc", "SAC"]


def test_actor_critic_rows_differ_by_exactly_their_switch(demo_samples, toy_env_factory) -> None:  # type: ignore[no-untyped-def]
    ctx = _ctx(demo_samples, toy_env_factory, reward=SLIDING20_READING)
    base = actor_critic_config("proposed", ctx)
    assert base.reward == SLIDING20_READING  # the world's reading reaches the learner
    assert base.mismatch(actor_critic_config("ablation", ctx)) == {"fuzzy_replay": (True, False)}
    assert base.mismatch(actor_critic_config("no-bc", ctx)) == {"bc_epochs": (base.bc_epochs, 0), "bc_coef": (base.bc_coef, 0.0)}
    lit = actor_critic_config("proposed-literal", ctx)
    assert lit == ACConfig.paper_literal(force_max_n=base.force_max_n, dforce_max_n=base.dforce_max_n, reward=SLIDING20_READING)
    with pytest.raises(ValueError, match="not an actor-critic row"):
        actor_critic_config("ADC", ctx)


def test_bc_only_is_the_warm_started_actor_without_rl(demo_samples, toy_env_factory) -> None:  # type: ignore[no-untyped-def]
    ctx = _ctx(demo_samples, toy_env_factory)
    ctl, info = build_controller("bc-only", ctx)
    c = info["curves"]
    assert c["pretrain_reward"] == [] and c["task_mean_reward"] == [] and len(c["bc_loss"]) == ACConfig().bc_epochs
    assert ctl.act(np.array([8.0, -8.0, 0.0]), np.zeros(3))[0] > 0.005  # follows the demonstrated response


def test_build_fitted_rows_and_refuse_unknown(demo_samples, toy_env_factory) -> None:  # type: ignore[no-untyped-def]
    ctx = _ctx(demo_samples, toy_env_factory)
    adc, info = build_controller("ADC", ctx)
    assert isinstance(adc, AdaptiveAdmittanceController) and info["fit_seconds"] >= 0 and "constants" in info
    gp, info = build_controller("GPRIL", ctx)
    assert isinstance(gp, GPRILController) and sum(info["samples_per_sub_motion"]) > 0
    with pytest.raises(ValueError, match="unknown controller 'PID'"):
        build_controller("PID", ctx)


def test_build_a_learned_row_writes_its_training_folder(demo_samples, toy_env_factory, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    ctx = _ctx(demo_samples, toy_env_factory, tmp_path)
    ctl, info = build_controller("no-bc", ctx)
    assert (tmp_path / "train_no-bc" / "model" / "model.pt").is_file()
    assert info["ac_config"]["bc_epochs"] == 0 and info["ac_config"]["bc_coef"] == 0 and len(info["curves"]["pretrain_reward"]) == BUDGETS["smoke"].pretrain_iters
    assert ctl.act(np.array([5.0, -5.0, 0.0]), np.zeros(3)).shape == (3,)

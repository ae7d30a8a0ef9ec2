"""Training loop on the toy env: both phases run, learn, checkpoint and resume."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from myocollab.control.actor_critic import ACConfig, ImitationActorCritic
from myocollab.control.train import TrainConfig, train_imitation_ac

torch.set_num_threads(1)
CFG = ACConfig(force_max_n=10.0, dforce_max_n=1.0, hidden_units=16, batch_per_partition=8, learning_starts=32, bc_epochs=0, bc_coef=0.0)


@pytest.mark.slow
def test_two_phases_learn_to_follow_the_operator(toy_env_factory: Any, tmp_path: Path) -> None:
    res = train_imitation_ac(toy_env_factory, CFG, TrainConfig(pretrain_iters=600, task_episodes=4, seed=0), out_dir=tmp_path)
    c = res.curves
    # pre-training improves the X reward (penalty for moving against the force goes away)
    assert np.mean(c.pretrain_reward[-150:]) > np.mean(c.pretrain_reward[:150]) + 0.3
    ctl = res.controller()
    v = ctl.act(np.array([8.0, -8.0, 0.0]), np.zeros(3))
    assert v[0] > 0 and v[1] < 0


def test_both_phases_run_and_write_their_artefacts(toy_env_factory: Any, tmp_path: Path) -> None:
    res = train_imitation_ac(toy_env_factory, CFG, TrainConfig(pretrain_iters=50, task_episodes=2, seed=0), out_dir=tmp_path)
    c = res.curves
    assert len(c.pretrain_reward) == 50 and len(c.task_mean_reward) == 2
    assert c.task_steps == [120, 120] and res.agent.n_updates_ > 0
    np.testing.assert_allclose(np.array(c.task_total_reward) / (3 * np.array(c.task_steps)), c.task_mean_reward)
    assert (tmp_path / "model" / "model.pt").is_file()
    curves = json.loads((tmp_path / "curves.json").read_text())
    assert curves["demo_reward_level"] == 2.0 and len(curves["task_mean_reward"]) == 2
    back = ImitationActorCritic.load(tmp_path / "model", expected_config=CFG)
    s = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_array_equal(back.mean_action(s), res.agent.mean_action(s))


def test_same_seed_repeats_other_seed_differs(toy_env_factory: Any) -> None:
    tc = TrainConfig(pretrain_iters=30, task_episodes=1, seed=3)
    a = train_imitation_ac(toy_env_factory, CFG, tc).curves.task_total_reward
    b = train_imitation_ac(toy_env_factory, CFG, tc).curves.task_total_reward
    c = train_imitation_ac(toy_env_factory, CFG, replace(tc, seed=4)).curves.task_total_reward
    assert a == b and a != c


def test_resume_continues_from_the_checkpoint(toy_env_factory: Any, tmp_path: Path) -> None:
    train_imitation_ac(toy_env_factory, CFG, TrainConfig(pretrain_iters=30, task_episodes=1, seed=1, checkpoint_every=1), out_dir=tmp_path)
    res = train_imitation_ac(
        toy_env_factory, CFG, TrainConfig(pretrain_iters=30, task_episodes=2, seed=1, checkpoint_every=1), out_dir=tmp_path, resume=True
    )
    assert len(res.curves.pretrain_reward) == 30  # not redone
    assert len(res.curves.task_mean_reward) == 2  # one more episode
    with pytest.raises(ValueError, match="another controller config"):
        train_imitation_ac(toy_env_factory, replace(CFG, hidden_units=8), TrainConfig(pretrain_iters=30, task_episodes=3), out_dir=tmp_path, resume=True)


def test_train_config_validation() -> None:
    with pytest.raises(ValueError, match="pretrain_iters"):
        TrainConfig(pretrain_iters=-1)
    with pytest.raises(ValueError, match="pretrain_axes"):
        TrainConfig(pretrain_axes=(3,))


def test_missing_reward_axes_is_a_clear_error(toy_env_factory: Any) -> None:
    class NoAxes:
        def __init__(self) -> None:
            self.env = toy_env_factory("pretrain")

        def reset(self, seed: int | None = None) -> Any:
            return self.env.reset(seed=seed)

        def step(self, a: np.ndarray) -> Any:
            o, r, te, tr, info = self.env.step(a)
            info.pop("reward_axes")
            return o, r, te, tr, info

        def close(self) -> None:
            pass

    with pytest.raises(KeyError, match="reward_axes"):
        train_imitation_ac(lambda m: NoAxes(), CFG, TrainConfig(pretrain_iters=3, task_episodes=0))


def test_sb3_rng_guard_restores_the_global_generators() -> None:
    import random

    from myocollab.control.train import _global_rng_guard

    random.seed(1)
    np.random.seed(1)  # noqa: NPY002 - this test checks the legacy global state
    torch.manual_seed(1)
    expected = (random.random(), np.random.random(), torch.rand(1))  # noqa: NPY002
    random.seed(1)
    np.random.seed(1)  # noqa: NPY002
    torch.manual_seed(1)
    with _global_rng_guard():
        random.seed(99)
        np.random.seed(99)  # noqa: NPY002
        torch.manual_seed(99)
        random.random()
    got = (random.random(), np.random.random(), torch.rand(1))  # noqa: NPY002
    assert got[0] == expected[0] and got[1] == expected[1] and torch.equal(got[2], expected[2])


def test_ac_config_from_demos_uses_the_95th_percentiles() -> None:
    from myocollab.control.demo_data import DemoSamples
    from myocollab.control.train import ac_config_from_demos

    rng = np.random.default_rng(0)
    f = rng.normal(0, 5, (400, 3))
    df = rng.normal(0, 0.5, (400, 3))
    s = DemoSamples(f, df, np.zeros((400, 3)), np.zeros(400, dtype=np.int64), 0.05)
    cfg = ac_config_from_demos(s, fuzzy_replay=False, hidden_units=8)
    assert cfg.force_max_n == pytest.approx(np.quantile(np.abs(f), 0.95))
    assert cfg.dforce_max_n == pytest.approx(np.quantile(np.abs(df), 0.95))
    assert not cfg.fuzzy_replay and cfg.hidden_units == 8

"""The learner parts of issue 11, each against a hand-computed case.

Squashed-policy entropy, the behaviour-cloning warm start, the terminal treatment of a success,
the paper-literal configuration (clip squash) and the refusal of a checkpoint from another world.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from myocollab.control.actor_critic import (
    ACConfig,
    ImitationACController,
    ImitationActorCritic,
    check_world,
    log1m_tanh_sq,
)
from myocollab.control.demo_data import DemoSamples
from myocollab.control.train import TrainConfig, train_imitation_ac
from myocollab.skill.reward import PAPER_READING, SLIDING20_READING

torch.set_num_threads(1)
SMALL = ACConfig(hidden_units=16, batch_per_partition=8, buffer_capacity=2000, learning_starts=8, bc_epochs=0, bc_coef=0.0)


def test_log1m_tanh_sq_matches_the_direct_formula() -> None:
    z = torch.tensor([0.0, 1.0, -2.5, 8.0, -30.0], dtype=torch.float64)
    direct = torch.log(1.0 - torch.tanh(z[:4]) ** 2)
    torch.testing.assert_close(log1m_tanh_sq(z[:4]), direct)
    assert float(log1m_tanh_sq(z[0])) == 0.0  # tanh'(0) = 1
    assert float(log1m_tanh_sq(torch.tensor(1.0, dtype=torch.float64))) == pytest.approx(-2 * math.log(math.cosh(1.0)))
    assert math.isfinite(float(log1m_tanh_sq(z[4])))  # no log(0) where tanh saturates in floating point
    assert float(log1m_tanh_sq(z[4])) == pytest.approx(2 * (math.log(2) - 30.0), rel=1e-12)


def test_squashed_entropy_falls_as_the_mean_saturates() -> None:
    agent = ImitationActorCritic(replace(SMALL, entropy_coef=1e-3), seed=0)
    sigma = torch.full((4000,), 0.1, dtype=torch.float64)
    gauss = 0.5 * math.log(2 * math.pi * math.e * 0.1**2)
    for mu_val, expect in ((0.0, gauss + float(log1m_tanh_sq(torch.tensor(0.0)))), (3.0, gauss - 2 * math.log(math.cosh(3.0)))):
        mu = torch.full((4000,), mu_val, dtype=torch.float64)
        h = agent._entropy(mu, sigma, torch.distributions.Normal(mu, sigma)).mean()
        # one-sample estimate of H(z) + E[log(1 - tanh^2 z)]; sigma = 0.1 is small: the log term ~ its value at mu
        assert float(h) == pytest.approx(expect, abs=0.05)
    gauss_only = ImitationActorCritic(replace(SMALL, entropy_of_squashed=False), seed=0)
    mu = torch.full((10,), 3.0, dtype=torch.float64)
    np.testing.assert_allclose(gauss_only._entropy(mu, sigma[:10], torch.distributions.Normal(mu, sigma[:10])).numpy(), gauss)


def test_behaviour_clone_fits_a_demonstrated_admittance() -> None:
    rng = np.random.default_rng(0)
    f = rng.uniform(-12, 12, 3000)
    df = rng.normal(0, 0.5, 3000)
    v = np.clip(0.002 * f, -0.02, 0.02)  # 2 mm/s per N
    cfg = replace(SMALL, force_max_n=10.0, dforce_max_n=1.0, bc_epochs=40)
    agent = ImitationActorCritic(cfg, seed=1)
    before = agent.mean_action(agent.normalise(np.array([5.0]), np.zeros(1)))[0]
    losses = agent.behaviour_clone(f, df, v)
    assert len(losses) == 40 and losses[-1] < 0.1 * losses[0]
    probe = np.array([-8.0, -2.0, 0.0, 2.0, 8.0])
    u = agent.mean_action(agent.normalise(probe, np.zeros(5))) * cfg.v_max_m_s
    np.testing.assert_allclose(u, 0.002 * probe, atol=1.5e-3)
    assert abs(before) < 0.05  # it started near zero speed
    with pytest.raises(ValueError, match="equal-length"):
        agent.behaviour_clone(f, df[:5], v)
    with pytest.raises(ValueError, match="NaN"):
        agent.behaviour_clone(np.array([np.nan]), np.zeros(1), np.zeros(1))


def test_success_bootstraps_the_absorbing_value_and_zero_does_not() -> None:
    one = np.array([1.0])
    for mode, expected in (("absorbing", 1.5 + 0.97 * 2.0 / (1 - 0.97)), ("zero", 1.5)):
        agent = ImitationActorCritic(replace(SMALL, terminal_success=mode, mirror_augment=False, fuzzy_replay=False), seed=0)
        agent.store(one, one, one, np.array([1.5]), one, one, terminal=True, success=True)
        agent.store(one, one, one, np.array([1.5]), one, one, terminal=True, success=False)  # a safety stop
        rewards = agent.replay.state_dict()["reward"][:2]
        np.testing.assert_allclose(rewards, [expected, 1.5])
        assert agent.terminal_value() == pytest.approx(2.0 / 0.03 if mode == "absorbing" else 0.0)


def test_paper_literal_config_clips_and_drops_every_addition() -> None:
    lit = ACConfig.paper_literal()
    assert (lit.squash, lit.entropy_coef, lit.ratio_max, lit.mirror_augment, lit.bc_epochs, lit.terminal_success) == (
        "clip", 0.0, 0.0, False, 0, "zero")
    assert not lit.normalize_advantage and lit.gamma == 0.97 and lit.reward == PAPER_READING
    agent = ImitationActorCritic(replace(lit, hidden_units=8), seed=0)
    with torch.no_grad():
        agent.actor.mu.bias.fill_(3.0)  # mean far past the limit
    np.testing.assert_array_equal(agent.mean_action(np.zeros((2, 2))), [1.0, 1.0])  # clip, not tanh
    z, u = agent.sample_action(np.zeros((50, 2)))
    np.testing.assert_array_equal(u, np.clip(z, -1, 1))


def test_config_json_round_trip_keeps_the_reward_reading() -> None:
    cfg = replace(SMALL, reward=SLIDING20_READING)
    back = ACConfig.from_json(cfg.to_json())
    assert back == cfg and back.reward == SLIDING20_READING
    with pytest.raises(ValueError, match="squash"):
        ACConfig(squash="sigmoid")
    with pytest.raises(ValueError, match="terminal_success"):
        ACConfig(terminal_success="maybe")
    with pytest.raises(ValueError, match="state_layout"):
        ACConfig(state_layout="F,dF,v")


def test_a_checkpoint_from_another_world_is_refused_with_both_values(tmp_path: Path) -> None:
    agent = ImitationActorCritic(SMALL, seed=0)
    agent.save(tmp_path / "ctl")
    ImitationACController.load(tmp_path / "ctl", cycle_s=0.05, v_max_m_s=0.02, reward=PAPER_READING)  # same world
    with pytest.raises(ValueError, match=r"cycle_s: checkpoint .* 0\.05 vs this run 0\.01"):
        ImitationACController.load(tmp_path / "ctl", cycle_s=0.01, v_max_m_s=0.02)
    with pytest.raises(ValueError, match=r"v_max_m_s: .*0\.02 vs this run 0\.05"):
        ImitationACController.load(tmp_path / "ctl", cycle_s=0.05, v_max_m_s=0.05)
    with pytest.raises(ValueError, match="reward: .*cumulative-pooled vs this run window20-per-axis"):
        check_world(SMALL, cycle_s=0.05, v_max_m_s=0.02, reward=SLIDING20_READING, source="checkpoint")


def _toy_demos() -> DemoSamples:
    rng = np.random.default_rng(3)
    f = rng.uniform(-12, 12, (400, 3))
    return DemoSamples(f, np.vstack([np.zeros((1, 3)), np.diff(f, axis=0)]), np.clip(0.002 * f, -0.02, 0.02),
                       np.zeros(400, dtype=np.int64), 0.05)


def test_training_runs_the_warm_start_and_needs_the_demos(toy_env_factory: Any) -> None:
    cfg = replace(SMALL, force_max_n=10.0, dforce_max_n=1.0, bc_epochs=40)
    with pytest.raises(ValueError, match="needs the demonstrations"):
        train_imitation_ac(toy_env_factory, cfg, TrainConfig(pretrain_iters=5, task_episodes=0))
    res = train_imitation_ac(toy_env_factory, cfg, TrainConfig(pretrain_iters=5, task_episodes=1), demos=_toy_demos())
    assert len(res.curves.bc_loss) == 40 and res.curves.bc_loss[-1] < res.curves.bc_loss[0]
    v = res.controller().act(np.array([8.0, -8.0, 0.5]), np.zeros(3))
    assert v[0] > 0.005 and v[1] < -0.005  # the warm start already follows the force


def test_training_refuses_an_env_with_another_reward_reading() -> None:
    from myocollab.control.train import assembly_env_factory

    factory = assembly_env_factory(0, reward_reading=SLIDING20_READING)
    with pytest.raises(ValueError, match="reward: ACConfig cumulative-pooled vs this run window20-per-axis"):
        train_imitation_ac(factory, SMALL, TrainConfig(pretrain_iters=2, task_episodes=0))


def test_bc_term_keeps_the_policy_near_the_demonstrations() -> None:
    """With rewards that pay moving against the force, the BC term holds the demonstrated response."""
    rng = np.random.default_rng(0)
    f_demo = rng.uniform(-10, 10, 2000)
    v_demo = np.clip(0.002 * f_demo, -0.02, 0.02)
    errors = {}
    for coef in (0.0, 1000.0):
        cfg = replace(SMALL, force_max_n=10.0, dforce_max_n=1.0, bc_coef=coef, mirror_augment=False, actor_lr=1e-3)
        agent = ImitationActorCritic(cfg, seed=2)
        agent.behaviour_clone(f_demo, np.zeros(2000), v_demo, epochs=30)
        agent.set_demonstrations(f_demo, np.zeros(2000), v_demo)
        for _ in range(300):  # transitions whose reward is higher the more the speed opposes the force
            f = rng.uniform(-10, 10, 3)
            z, u = agent.sample_action(agent.normalise(f, np.zeros(3)))
            agent.store(f, np.zeros(3), z, -np.sign(f) * u * 10.0, f, np.zeros(3), False)
        for _ in range(300):
            agent.update()
        probe = np.linspace(-8, 8, 9)
        u = agent.mean_action(agent.normalise(probe, np.zeros(9))) * cfg.v_max_m_s
        errors[coef] = float(np.abs(u - 0.002 * probe).mean())
    assert errors[1000.0] < 0.5 * errors[0.0]
    assert errors[1000.0] < 2e-3  # within 2 mm/s of the demonstrated response


def test_bc_coef_is_validated_and_off_in_the_literal_learner() -> None:
    with pytest.raises(ValueError, match="bc_coef"):
        ACConfig(bc_coef=-1.0)
    assert ACConfig.paper_literal().bc_coef == 0.0 and ACConfig().bc_coef > 0

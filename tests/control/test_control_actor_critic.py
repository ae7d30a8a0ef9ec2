"""Imitation actor-critic: Eq. 26 by hand, shapes, a toy bandit, NaN safety, save/load."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from myocollab.control.actor_critic import (
    ACConfig,
    ImitationACController,
    ImitationActorCritic,
    td_advantage,
)
from myocollab.control.replay import PartitionedReplay, ReplayBuffer
from myocollab.interfaces import Controller

torch.set_num_threads(1)
SMALL = ACConfig(hidden_units=16, batch_per_partition=8, buffer_capacity=2000, learning_starts=8)


def test_td_advantage_by_hand_and_shape_guard() -> None:
    r = torch.tensor([1.0, 2.0])
    v = torch.tensor([0.5, 1.0])
    v2 = torch.tensor([2.0, 4.0])
    term = torch.tensor([False, True])
    # 1 + .97*2 - .5 = 2.44 ; 2 + 0 - 1 = 1
    torch.testing.assert_close(td_advantage(r, v, v2, term, 0.97), torch.tensor([2.44, 1.0]))
    with pytest.raises(ValueError, match="1-D"):
        td_advantage(r, v.reshape(-1, 1), v2, term, 0.97)  # (B,1) vs (B,) would broadcast to (B,B)


def test_network_heads_are_one_dimensional() -> None:
    agent = ImitationActorCritic(SMALL, seed=0)
    s = torch.zeros(5, 2, dtype=torch.float64)
    mu, sigma = agent.actor(s)
    assert mu.shape == (5,) and sigma.shape == (5,)
    assert agent.critic(s, mu).shape == (5,)
    assert torch.all(sigma >= SMALL.sigma_min) and torch.all(sigma <= SMALL.sigma_max)
    np.testing.assert_allclose(sigma.detach().numpy(), SMALL.init_sigma, atol=1e-9)


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="gamma"):
        ACConfig(gamma=1.0)
    with pytest.raises(ValueError, match="force_max_n"):
        ACConfig(force_max_n=0.0)
    with pytest.raises(ValueError, match="batch_per_partition"):
        ACConfig(batch_per_partition=0)
    with pytest.raises(ValueError, match="sigma"):
        ACConfig(init_sigma=5.0)
    with pytest.raises(ValueError, match="unknown"):
        ACConfig.from_json({"bogus": 1})
    assert ACConfig().batch_size == 4 * ACConfig().batch_per_partition


def test_fuzzy_flag_selects_the_replay() -> None:
    assert isinstance(ImitationActorCritic(SMALL).replay, PartitionedReplay)
    assert isinstance(ImitationActorCritic(replace(SMALL, fuzzy_replay=False)).replay, ReplayBuffer)


@pytest.mark.parametrize("fuzzy", [True, False])
def test_learns_to_move_with_the_force_on_a_bandit(fuzzy: bool) -> None:
    """One-step toy world (terminal every step): reward 1 when v*F > 0 else -1 (the C2 penalty)."""
    cfg = replace(SMALL, fuzzy_replay=fuzzy, actor_lr=3e-3, critic_lr=3e-3)
    agent = ImitationActorCritic(cfg, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(250):  # bounded
        f = rng.uniform(-10, 10, 3)
        df = rng.uniform(-1, 1, 3)
        z, u = agent.sample_action(agent.normalise(f, df))
        r = np.where(u * f > 0, 1.0, -1.0)
        agent.store(f, df, z, r, f, df, terminal=True)
        if agent.ready():
            agent.update()
    f_test = np.array([-8.0, -4.0, 4.0, 8.0])
    mu = agent.mean_action(agent.normalise(f_test, np.zeros(4)))
    assert np.all(np.sign(mu) == np.sign(f_test))


def test_store_classifies_per_axis_and_checks_lengths() -> None:
    agent = ImitationActorCritic(SMALL)
    part = agent.store(np.array([10.0, 0.0, -5.0]), np.array([1.0, 0.0, 0.0]), np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3), False)
    assert part.shape == (3,)
    assert len(agent.replay) == 6  # each transition also stored mirrored
    # mirrored copies: (-F, -dF, -z) with the same reward, classified by their own cell
    agent2 = ImitationActorCritic(replace(SMALL, mirror_augment=False))
    agent2.store(np.array([10.0, 0.0, -5.0]), np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3), False)
    assert len(agent2.replay) == 3
    # the mirrored copies: (-F, -dF, -z), same reward
    single = ImitationActorCritic(replace(SMALL, fuzzy_replay=False))
    single.store(np.array([10.0, 0.0, -5.0]), np.array([1.0, 0.5, 0.0]), np.array([0.3, -0.2, 0.1]), np.array([1.0, 2.0, 3.0]),
                 np.zeros(3), np.zeros(3), False)
    d = single.replay.state_dict()
    np.testing.assert_allclose(d["state"][3:], -d["state"][:3])
    np.testing.assert_allclose(d["action"], [0.3, -0.2, 0.1, -0.3, 0.2, -0.1])
    np.testing.assert_allclose(d["reward"], [1, 2, 3, 1, 2, 3])
    with pytest.raises(ValueError, match="actions"):
        agent.store(np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3), np.zeros(3), np.zeros(3), False)


def test_controller_is_deterministic_clamped_and_refuses_nan() -> None:
    agent = ImitationActorCritic(SMALL, seed=1)
    ctl = ImitationACController(agent)
    assert isinstance(ctl, Controller)
    with torch.no_grad():
        agent.actor.mu.weight.fill_(10.0)
    v1 = ctl.act(np.array([50.0, -50.0, 1.0]), np.zeros(3))
    np.testing.assert_array_equal(v1, ctl.act(np.array([50.0, -50.0, 1.0]), np.zeros(3)))
    assert np.all(np.abs(v1) <= 0.02)
    with torch.no_grad():
        agent.actor.mu.bias.fill_(float("nan"))
    v = ctl.act(np.ones(3), np.zeros(3))
    np.testing.assert_array_equal(v, np.zeros(3))
    assert ctl.nonfinite_commands_ == 1
    z, u = agent.sample_action(agent.normalise(np.ones(3), np.zeros(3)))
    assert np.all(z == 0.0) and np.all(u == 0.0)
    assert agent.nonfinite_actions_ == 3


def test_controller_numpy_mean_equals_torch_policy_and_follows_updates() -> None:
    agent = ImitationActorCritic(SMALL, seed=2)
    ctl = ImitationACController(agent)
    rng = np.random.default_rng(4)
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.add_(torch.randn(p.shape, dtype=p.dtype, generator=torch.Generator().manual_seed(p.numel())))
    for _ in range(200):  # inside and beyond the state clip
        f, df = rng.normal(0, 30, 3), rng.normal(0, 200, 3)
        ref = agent.policy(agent.normalise(f, df))[0]
        np.testing.assert_allclose(ctl.mean_np(f, df), ref, rtol=0, atol=1e-12)
    f, df = np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.0, -4.0])
    ctl.act(f, df)
    with torch.no_grad():  # an in-place update (as the optimiser does) is seen
        agent.actor.body[2].weight.mul_(-1.5)
    np.testing.assert_allclose(ctl.mean_np(f, df), agent.policy(agent.normalise(f, df))[0], rtol=0, atol=1e-12)
    agent.actor = type(agent.actor)(SMALL.hidden_units, SMALL.init_sigma, SMALL.sigma_min, SMALL.sigma_max).double()  # a new actor
    np.testing.assert_allclose(ctl.mean_np(f, df), agent.policy(agent.normalise(f, df))[0], rtol=0, atol=1e-12)
    with torch.no_grad():
        agent.actor.body[0].bias.fill_(float("nan"))
    assert np.all(np.isnan(ctl.mean_np(f, df)))


def test_same_seed_same_agent_other_seed_other_agent() -> None:
    s = np.random.default_rng(0).normal(size=(6, 2))
    a, b, c = (ImitationActorCritic(SMALL, seed=k) for k in (5, 5, 6))
    np.testing.assert_array_equal(a.sample_action(s)[0], b.sample_action(s)[0])
    assert not np.array_equal(a.sample_action(s)[0], c.sample_action(s)[0])
    # construction must not move the global torch RNG
    torch.manual_seed(123)
    expected = torch.rand(1)
    torch.manual_seed(123)
    ImitationActorCritic(SMALL, seed=9)
    assert torch.equal(torch.rand(1), expected)


def test_save_load_round_trip_and_config_mismatch(tmp_path: Path) -> None:
    agent = ImitationActorCritic(SMALL, seed=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        f = rng.normal(0, 5, 3)
        agent.store(f, np.zeros(3), rng.uniform(-1, 1, 3), rng.normal(size=3), f, np.zeros(3), False)
    agent.update()
    agent.save(tmp_path / "ck")
    back = ImitationActorCritic.load(tmp_path / "ck", expected_config=SMALL)
    s = rng.normal(size=(7, 2))
    np.testing.assert_array_equal(agent.mean_action(s), back.mean_action(s))
    assert back.n_updates_ == 1
    with pytest.raises(ValueError, match="hidden_units: checkpoint 16 vs requested 64"):
        ImitationActorCritic.load(tmp_path / "ck", expected_config=replace(SMALL, hidden_units=64))
    # a tampered config (other widths than the weights) is refused clearly
    meta = json.loads((tmp_path / "ck" / "config.json").read_text())
    meta["config"]["hidden_units"] = 32
    (tmp_path / "ck" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="does not match"):
        ImitationActorCritic.load(tmp_path / "ck")
    with pytest.raises(FileNotFoundError, match="not found"):
        ImitationActorCritic.load(tmp_path / "nowhere")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "config.json").write_text('{"kind": "other"}')
    (tmp_path / "bad" / "model.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="kind"):
        ImitationActorCritic.load(tmp_path / "bad")


def test_controller_warm_up_binds_the_kernel_and_changes_no_command() -> None:
    """``warm_up`` compiles the actor kernel before the first cycle and leaves the commands as they are."""
    agent = ImitationActorCritic(SMALL, seed=3)
    warm, cold = ImitationACController(agent), ImitationACController(agent)
    assert warm._kernel is None
    warm.warm_up()
    assert warm._kernel is not None and warm.nonfinite_commands_ == 0
    f, df = np.array([12.0, -4.0, 2.5]), np.array([30.0, 0.0, -8.0])
    np.testing.assert_array_equal(warm.act(f, df), cold.act(f, df))

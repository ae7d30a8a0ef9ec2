"""Controller checkpoints carry the rig they were trained on (issue 13) and refuse another."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from myocollab.control.actor_critic import CONFIG_FILE, ACConfig, ImitationACController, ImitationActorCritic
from myocollab.rig import Rig, RigMismatch, RigNotice

SMALL = dict(hidden_units=8, batch_per_partition=4, buffer_capacity=100, learning_starts=4, bc_epochs=0, bc_coef=0.0)


def test_config_for_rig_takes_cycle_and_speed_from_the_rig() -> None:
    rig = Rig.build(control_cycle_s=0.01, v_max_m_s=0.015)
    cfg = ACConfig.for_rig(rig, **SMALL)
    assert (cfg.cycle_s, cfg.v_max_m_s) == (0.01, 0.015)
    assert cfg.rig().timing.control_cycle_s == 0.01 and cfg.rig().limits.v_max_m_s == 0.015
    with pytest.raises(ValueError, match="come from the rig"):
        ACConfig.for_rig(rig, cycle_s=0.05)


def test_checkpoint_stores_its_rig_and_refuses_another(tmp_path: Path) -> None:
    rig = Rig.build(participant_seed=3, arm="myoarm", watchdog_cycles=4)
    agent = ImitationActorCritic(ACConfig.for_rig(rig, **SMALL), seed=0)
    agent.save(tmp_path / "ctl", rig=rig)
    assert Rig.from_dict(json.loads((tmp_path / "ctl" / CONFIG_FILE).read_text())["rig"]) == rig
    assert ImitationActorCritic.load(tmp_path / "ctl", rig=rig).rig_ == rig
    ImitationACController.load(tmp_path / "ctl", rig=rig.with_participant(seed=9))  # another person: fine
    with pytest.raises(RigMismatch, match=r"timing.control_cycle_s: checkpoint .*ctl 0.05 vs this rig 0.01"):
        ImitationACController.load(tmp_path / "ctl", rig=Rig.build(control_cycle_s=0.01, watchdog_cycles=4))
    with pytest.raises(RigMismatch, match=r"limits.watchdog_cycles: checkpoint .*ctl 4 vs this rig 2"):
        ImitationActorCritic.load(tmp_path / "ctl", rig=Rig())
    with pytest.raises(RigMismatch, match="limits.v_max_m_s: the rig given to save.. 0.01 vs ACConfig.v_max_m_s 0.02"):
        agent.save(tmp_path / "bad", rig=Rig.build(v_max_m_s=0.01))


def test_checkpoint_written_before_rigs_loads_with_the_config_rig(tmp_path: Path) -> None:
    cfg = ACConfig(cycle_s=0.02, **SMALL)
    ImitationActorCritic(cfg, seed=0).save(tmp_path / "old")
    meta = json.loads((tmp_path / "old" / CONFIG_FILE).read_text())
    del meta["rig"]
    (tmp_path / "old" / CONFIG_FILE).write_text(json.dumps(meta))
    with pytest.warns(RigNotice, match="stores no rig"):
        agent = ImitationActorCritic.load(tmp_path / "old", rig=Rig.build(control_cycle_s=0.02))
    assert agent.rig_.timing.control_cycle_s == 0.02


def test_controllers_are_built_for_the_rig_of_their_world() -> None:
    """A non-default rig reaches the learner's config and the baselines' clamp; training checks it."""
    from myocollab.control.registry import BUDGETS, BuildContext, actor_critic_config, build_controller
    from myocollab.control.train import _check_env_world
    from myocollab.experiments.assembly_compare import prepare_participant

    rig = Rig.build(participant_seed=1, control_cycle_s=0.02, v_max_m_s=0.01)
    setup = prepare_participant(1, n_demos=1, rig=rig)
    assert setup.criteria.dt_s == 0.02 and setup.criteria.rig == rig
    ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["smoke"], 0, None, None, setup.reward, setup.rig)
    for variant in ("proposed", "proposed-literal"):
        cfg = actor_critic_config(variant, ctx)
        assert (cfg.cycle_s, cfg.v_max_m_s) == (0.02, 0.01)
        env = setup.env_factory("assembly")
        _check_env_world(env, cfg)  # the world and the learner agree
    adc, _ = build_controller("ADC", ctx)
    assert adc.v_max_m_s == 0.01 and adc.cycle_s == 0.02
    with pytest.raises(RigMismatch, match="participant 2 on the 'light' arm, but the rig is participant 1"):
        prepare_participant(2, n_demos=1, rig=rig)

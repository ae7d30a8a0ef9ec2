"""The Gymnasium environment: contract, determinism, safety boundary, task outcomes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import myocollab.sim.assembly as asm
from myocollab.sim.assembly import AssemblyConfig, HumanFollower
from myocollab.sim.assembly.env import CollabAssemblyEnv
from myocollab.sim.assembly.task import TrialRecord

SHORT = AssemblyConfig(time_limit_s=2.0)


def make(reward, **kw) -> CollabAssemblyEnv:
    kw.setdefault("config", SHORT)
    return CollabAssemblyEnv(reward=reward, **kw)


def test_registered_and_checks(reward) -> None:
    assert asm.ENV_ID in gym.registry
    env = gym.make(asm.ENV_ID, reward=reward, config=SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_and_info(reward) -> None:
    env = make(reward)
    obs, info = env.reset(seed=1)
    assert obs.shape == (6,) and env.observation_space.contains(obs)
    assert env.action_space.shape == (3,)
    assert np.isclose(env.action_space.high, 0.02).all()
    obs1, r, term, trunc, info = env.step(np.array([0.01, 0.0, 0.0]))
    obs2, *_ = env.step(np.array([0.01, 0.0, 0.0]))
    np.testing.assert_allclose(obs2[3:], obs2[:3] - obs1[:3])  # dF_d is the change per cycle
    for key in (
        "reward_terms", "reward_axes", "true_force_n", "contact_force_n", "velocity_cmd",
        "velocity_achieved", "position_m", "insertion_mm", "error_mm", "phase", "success", "safety_stop",
    ):
        assert key in info, key
    assert info["reward_axes"].shape == (3,)
    assert info["phase"] in asm.PHASES


def test_nan_action_gives_zero_velocity_and_flag(reward) -> None:
    env = make(reward)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([np.nan, 0.01, 0.0]))
    assert info["action_nonfinite"] is True
    np.testing.assert_array_equal(info["velocity_cmd"], np.zeros(3))
    _, _, _, _, info = env.step(np.array([1.0, -1.0, 0.0]))
    assert info["action_nonfinite"] is False and info["action_clamped"] is True
    np.testing.assert_allclose(info["velocity_cmd"], [0.02, -0.02, 0.0])


def _rollout(env: CollabAssemblyEnv, seed: int, n: int) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(n):
        obs, *_ = env.step(np.array([0.01, 0.005 * np.sin(k), 0.0]))
        out.append(obs)
    return np.asarray(out)


def test_reset_seed_is_reproducible_and_seeds_differ(reward) -> None:
    env = make(reward)
    a = _rollout(env, 3, 20)
    b = _rollout(env, 3, 20)
    c = _rollout(env, 4, 20)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    # another participant behaves differently with the same episode seed
    d = _rollout(make(reward, participant_seed=7), 3, 20)
    assert not np.allclose(a, d)


def test_truncated_at_time_limit_not_terminated(reward) -> None:
    env = make(reward)
    env.reset(seed=0)
    n = 0
    for _ in range(SHORT.max_cycles):
        _, _, term, trunc, info = env.step(np.zeros(3))
        n += 1
        if term or trunc:
            break
    assert trunc and not term and n == SHORT.max_cycles
    assert info["trial"]["success"] is False
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_ramming_controller_hits_safety_stop(reward) -> None:
    """Straight down from a point beside the hole: > 50 N stops the trial at once."""
    env = make(reward, config=AssemblyConfig(start_offset_m=(0.004, 0.0, 0.003)))
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.array([0.0, 0.0, -0.02]))
        if term or trunc:
            break
    assert term and info["safety_stop"] and not info["success"]
    assert info["contact_force_n"] > 50.0 and info["safety_reason"] == "contact_force"


@pytest.mark.parametrize("seed", [0, 1])
def test_follower_assembles_with_the_operator(reward, seed: int, tmp_path) -> None:
    """The human follower as controller: the operator brings the peg in within 30 s."""
    env = make(reward, config=AssemblyConfig(), participant_seed=seed)
    ctrl = HumanFollower()
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    phases = []
    for _ in range(env.config.max_cycles):
        obs, _, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
        phases.append(info["phase"])
        if term or trunc:
            break
    assert info["success"] and term and not info["safety_stop"]
    assert info["insertion_mm"] > 10.0
    assert info["error_mm"] < 1.0
    rec = env.trial_record()
    assert rec.success and rec.assembly_time_s is not None and rec.assembly_time_s < 30.0
    assert rec.peak_contact_force_n < 50.0
    # the four sub-motions occur, in order
    firsts = [phases.index(p) for p in asm.PHASES]
    assert firsts == sorted(firsts)
    back = TrialRecord.from_dict(rec.to_dict())
    np.testing.assert_array_equal(back.position_m, rec.position_m)
    assert back.phase == rec.phase
    path = rec.save_json(tmp_path / "trial.json")
    again = TrialRecord.load_json(path)
    np.testing.assert_array_equal(again.force_obs_n, rec.force_obs_n)
    assert again.assembly_time_s == rec.assembly_time_s
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="bad.json"):
        TrialRecord.load_json(tmp_path / "bad.json")


def test_pretrain_mode_moves_back_and_forth_along_x(reward) -> None:
    env = make(reward, mode="pretrain", config=AssemblyConfig(time_limit_s=20.0))
    ctrl = HumanFollower()
    obs, _ = env.reset(seed=2)
    ctrl.reset()
    xs, fx = [], []
    for _ in range(env.config.max_cycles):
        obs, _, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
        xs.append(info["position_m"][0])
        fx.append(info["true_force_n"][0])
        assert not info["success"] and info["contact_force_n"] == 0.0
        if term or trunc:
            break
    assert trunc and not term
    xs_a = np.asarray(xs)
    assert xs_a.max() - xs_a.min() > 0.04  # strokes along X
    assert (np.asarray(fx) > 3).any() and (np.asarray(fx) < -3).any()  # both directions
    pos = np.asarray(env.trial_record().position_m)
    assert np.ptp(pos[:, 1]) < 0.005 and np.ptp(pos[:, 2]) < 0.005


def test_constructor_refusals(reward) -> None:
    with pytest.raises(ValueError, match="force_source"):
        CollabAssemblyEnv(reward=reward, force_path="estimated")
    with pytest.raises(ValueError, match="force_path"):
        CollabAssemblyEnv(reward=reward, force_path="magic")
    with pytest.raises(ValueError, match="mode"):
        CollabAssemblyEnv(reward=reward, mode="dance")


def test_render_rgb_array(reward) -> None:
    env = make(reward, render_mode="rgb_array")
    env.reset(seed=0)
    try:
        img = env.render()
    except Exception as exc:  # pragma: no cover - machines without EGL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert img is not None and img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert img.std() > 1.0
    check_env(env)  # including Gymnasium's render checks
    env.close()


def test_any_action_becomes_a_safe_command(reward) -> None:
    from hypothesis import given, settings
    from hypothesis import strategies as st

    env = make(reward, config=AssemblyConfig(time_limit_s=30.0))
    env.reset(seed=0)
    elem = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.05, 0.05))

    @settings(max_examples=60, deadline=None, database=None)
    @given(st.lists(elem, min_size=3, max_size=3))
    def check(a: list) -> None:
        if env._done:
            env.reset(seed=0)
        action = np.asarray(a, dtype=np.float64)
        _, _, _, _, info = env.step(action)
        v = info["velocity_cmd"]
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= 0.02)
        assert info["action_nonfinite"] == (not np.all(np.isfinite(action)))
        if info["action_nonfinite"]:
            assert np.all(v == 0.0)

    check()

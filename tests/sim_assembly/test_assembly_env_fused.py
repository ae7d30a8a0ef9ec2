"""The environment's compiled step against its definitions: the same numbers, bit for bit.

``CollabAssemblyEnv.step`` runs the expert reward, the operator and the sensor noise in one
compiled call (``_world_kernel``) and the observation and log in another (``_record_kernel``).
Each fused part is compared here with the Python-level definition it replaces.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from myocollab.interfaces import ObsLayout
from myocollab.sim.assembly import AssemblyConfig, HumanFollower
from myocollab.sim.assembly._draws import NormalDraws, draws_size, take_draw
from myocollab.sim.assembly.env import CollabAssemblyEnv, _clip, default_criteria
from myocollab.sim.assembly.operator import _CONTACT, OperatorParams, SimulatedOperator
from myocollab.sim.assembly.task import assembly_error_mm
from myocollab.skill.reward import ExpertReward

SHORT = AssemblyConfig(time_limit_s=4.0)


def test_block_draws_equal_one_call_per_cycle() -> None:
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    buf = np.zeros(5 + draws_size(4))
    draws = NormalDraws(buf, 5, a, rows=4)
    take = take_draw.compiled()
    got = []
    for k in range(11):  # Python and compiled takes interleaved, three refills
        if k % 2:
            got.append(draws.next().copy())
        else:
            d = take(buf, 5)
            got.append(buf[d : d + 3].copy())
            if draws.used_up():
                draws.refill()
    want = np.array([b.standard_normal(3) for _ in range(11)])
    np.testing.assert_array_equal(np.array(got), want)
    assert buf[:5].tolist() == [0.0] * 5  # the region only
    for _ in range(4 - int(buf[5])):
        take(buf, 5)
    with pytest.raises(RuntimeError, match="used up"):
        take(buf, 5)  # a caller that forgot to refill is stopped, not handed memory beyond the block
    with pytest.raises(ValueError, match="rows must be >= 1"):
        NormalDraws(buf, 0, a, rows=0)


def test_fused_operator_step_equals_plan_then_force_with_a_draw_per_cycle() -> None:
    cfg = AssemblyConfig()
    p = OperatorParams.sample(3)
    fused, ref = SimulatedOperator(p, cfg), SimulatedOperator(p, cfg)
    start = np.array([-cfg.start_offset_m[0], -cfg.start_offset_m[1], cfg.start_offset_m[2]])
    fused.reset(start, np.random.default_rng(11))
    ref.reset(start)
    ref_rng = np.random.default_rng(11)
    inputs = np.random.default_rng(0)
    pos = start.copy()
    for k in range(300):
        pos = pos + inputs.normal(0, 1e-3, 3)
        vel = inputs.normal(0, 0.01, 3)
        frc = inputs.normal(0, 5.0, 3) if k > 150 else np.zeros(3)
        out = fused.step(pos, vel, frc)
        # the definition: plan, then the force law with one standard_normal(3) of the generator
        code = ref._plan_fn(ref._s, ref._hist, ref._prm, pos, vel, frc, False, ref._seen)
        f = np.empty(3)
        ref._force_fn(ref._s, ref._prm, ref._seen, ((code >> 2) & 15) == _CONTACT, ref_rng.standard_normal(3), f)
        np.testing.assert_array_equal(out.force_n, f)


class _Delegating:
    """An ExpertReward behind another type: the environment steps it in Python (the definition)."""

    def __init__(self, inner: ExpertReward) -> None:
        self.inner = inner
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []

    def reset(self) -> None:
        self.inner.reset()
        self.seen = []

    def step(self, force_n: np.ndarray, velocity_m_s: np.ndarray) -> Any:
        self.seen.append((force_n, force_n.copy()))
        return self.inner.step(force_n, velocity_m_s)


def _trial(env: CollabAssemblyEnv, seed: int) -> list[Any]:
    ctrl = HumanFollower()
    obs, info = env.reset(seed=seed)
    ctrl.reset()
    out: list[Any] = [obs, info]
    for _ in range(env.config.max_cycles):
        obs, r, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    out.append(env.trial_record().to_dict())
    return out


@pytest.mark.parametrize("velocity", ["commanded", "achieved"])
def test_fused_reward_equals_expert_reward_step(velocity: str) -> None:
    crit = default_criteria(SHORT)
    fused = CollabAssemblyEnv(config=SHORT, participant_seed=2, reward_velocity=velocity, extra_obs=True)
    wrapped = _Delegating(ExpertReward(crit, dt_s=SHORT.control_cycle_s))
    slow = CollabAssemblyEnv(config=SHORT, participant_seed=2, reward_velocity=velocity, extra_obs=True, reward=wrapped)
    assert fused._expert and not slow._expert
    a, b = _trial(fused, 4), _trial(slow, 4)
    assert len(a) == len(b) > 40
    np.testing.assert_array_equal(a[0], b[0])
    for x, y in zip(a[2:-1], b[2:-1], strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1] and x[2:4] == y[2:4]
        assert x[4]["reward_terms"] == y[4]["reward_terms"]
        np.testing.assert_array_equal(x[4]["reward_axes"], y[4]["reward_axes"])
        np.testing.assert_array_equal(x[4]["true_force_n"], y[4]["true_force_n"])
    assert a[-1] == b[-1]
    # a replaced reward model is handed arrays of its own, not views the next step overwrites
    assert all(np.array_equal(f, f0) for f, f0 in wrapped.seen)


def test_observation_and_error_equal_obs_layout_pack_and_eq29() -> None:
    env = CollabAssemblyEnv(config=SHORT, participant_seed=1, extra_obs=True)
    ctrl = HumanFollower()
    obs, _ = env.reset(seed=0)
    prev = obs[:3].copy()
    for _ in range(30):
        obs, _, _, _, info = env.step(ctrl.act(obs[:3], obs[3:]))
        f = env._f_obs.copy()
        want = env.obs_layout.pack(f, f - prev, info["position_m"], env.physics.velocity_m_s())
        np.testing.assert_array_equal(obs, want)
        assert info["error_mm"] == assembly_error_mm(info["position_m"])
        prev = f
    clip = _clip.compiled()
    lay = ObsLayout()
    x = np.array([-1e9, -200.0, -199.9, -0.0, 0.0, 3.5, 200.0, 250.0, math.inf, -math.inf, math.nan, 1e-300])
    for i in range(0, x.size, 3):
        v = x[i : i + 3]
        got = np.array([clip(float(e), lay.limit) for e in np.concatenate([v, v])])
        np.testing.assert_array_equal(got, lay.pack(v, v))
        assert np.array_equal(np.signbit(got), np.signbit(lay.pack(v, v)))


def test_trial_record_before_any_step_is_empty() -> None:
    env = CollabAssemblyEnv(config=SHORT, participant_seed=0)
    env.reset(seed=0)
    rec = env.trial_record()
    assert rec.t_s.shape == (0,) and rec.force_true_n.shape == (0, 3) and rec.phase == []
    env.step(np.zeros(3))
    rec = env.trial_record()
    assert rec.force_obs_n.shape == (1, 3) and rec.force_obs_n.flags.c_contiguous and rec.t_s[0] == SHORT.control_cycle_s


def _follower_reference(params: Any, alpha: float, forces: np.ndarray) -> np.ndarray:
    """The follower's law in plain Python floats (numpy's tanh, as the follower uses)."""
    v = [0.0, 0.0, 0.0]
    vm, dz, scale = params.v_max_m_s, params.deadzone_n, params.damping_n_s_m * params.v_max_m_s
    out = []
    for f in forces:
        x = [float(e) for e in f]
        if not math.isfinite(sum(x)):
            x = [0.0, 0.0, 0.0]
        arg = np.array([math.copysign(max(abs(e) - dz, 0.0), e) / scale if e != 0.0 else 0.0 for e in x])
        th = np.tanh(arg).tolist()
        v = [vi + alpha * (vm * ti - vi) for vi, ti in zip(v, th, strict=True)]
        out.append([min(max(vi, -vm), vm) for vi in v])
    return np.array(out)


def test_follower_equals_its_law_in_python_floats() -> None:
    rng = np.random.default_rng(3)
    forces = rng.normal(0.0, 8.0, (200, 3))
    forces[10] = [0.4, -0.4, 0.0]  # exactly the dead zone, and zero
    forces[11] = [np.nan, 1.0, 2.0]  # not finite: no push at all
    forces[12] = [1e6, -1e6, 3.0]  # saturates
    ctrl = HumanFollower()
    got = np.array([ctrl.act(f, np.zeros(3)) for f in forces])
    np.testing.assert_array_equal(got, _follower_reference(ctrl.params, ctrl._alpha, forces))
    ctrl.reset()
    want = _follower_reference(ctrl.params, ctrl._alpha, np.array([[1.0, 2.0, 3.0]]))[0]
    np.testing.assert_array_equal(ctrl.act([1, 2, 3], np.zeros(3)), want)  # a list of ints is converted


def test_non_finite_estimate_is_observed_as_zero_on_the_fused_path() -> None:
    """Infinite sensor noise: every estimate is non-finite, so the compiled step's observation (made
    for a finite estimate) is made again with zero force, and the safety rule zeroes the command."""
    cfg = AssemblyConfig(time_limit_s=1.0, force_sensor_noise_n=math.inf)
    env = CollabAssemblyEnv(config=cfg, extra_obs=True, participant_seed=0)
    env.reset(seed=0)
    for _ in range(5):
        obs, _, _, _, info = env.step(np.array([0.01, -0.005, 0.0]))
        np.testing.assert_array_equal(obs[:6], np.zeros(6))
        np.testing.assert_array_equal(obs[6:9], info["position_m"])
        np.testing.assert_array_equal(info["velocity_cmd"], np.zeros(3))
        assert info["safety_flags"] & 64  # Stop.NONFINITE_FORCE
    np.testing.assert_array_equal(env.trial_record().force_obs_n, np.zeros((5, 3)))


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_env_mid_trial_continues_like_the_original(how: str) -> None:
    """The env, operator, follower and draws keep views of flat buffers; a copy rebinds them to its own."""
    import copy
    import pickle

    env, ctrl = CollabAssemblyEnv(config=SHORT, participant_seed=3), HumanFollower()
    obs, _ = env.reset(seed=2)
    for _ in range(70):  # past one refill of the 64-row noise blocks
        obs, *_ = env.step(ctrl.act(obs[:3], obs[3:]))
    dup = copy.deepcopy if how == "deepcopy" else (lambda x: pickle.loads(pickle.dumps(x)))
    env2, ctrl2 = dup(env), dup(ctrl)
    o1 = o2 = obs
    for _ in range(10):
        o1, r1, *_, i1 = env.step(ctrl.act(o1[:3], o1[3:]))
        o2, r2, *_, i2 = env2.step(ctrl2.act(o2[:3], o2[3:]))
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and i1["reward_terms"] == i2["reward_terms"]
    assert env.trial_record().to_dict() == env2.trial_record().to_dict()


def test_follower_copy_acts_on_its_own_state() -> None:
    import copy

    f = HumanFollower()
    push = np.array([8.0, -3.0, 1.0])
    for _ in range(3):
        f.act(push, np.zeros(3))
    g = copy.deepcopy(f)
    expect = [f.act(push, np.zeros(3)).copy() for _ in range(4)]
    assert np.array_equal(np.array([g.act(push, np.zeros(3)) for _ in range(4)]), np.array(expect))

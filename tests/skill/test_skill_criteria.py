"""Eq. 11-16 against hand-computed cases, every zero-denominator rule, and extract_skill."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myocollab.data.demos import Demonstration
from myocollab.skill.criteria import (
    NO_EFFECTIVE_MOTION,
    NO_MOTION,
    OK,
    TOO_FEW_SAMPLES,
    SkillCriteria,
    comfort,
    equivalent_force_cnt,
    equivalent_force_imt,
    extract_skill,
    resample_to_cycle,
    score_trial,
    smoothness,
    smoothness_reward,
)

# x moves with the force; y never moves; z moves once with and once against the force
FORCE = np.array([[2.0, 5.0, 1.0], [4.0, 5.0, -1.0]])
DX = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 1.0]])


def test_eq11_hand_computed_and_no_motion() -> None:
    r = equivalent_force_imt(FORCE, DX)
    # x: (|2*1| + |4*1|) / 2 = 3; y: no motion -> 0; z: (1 + 1) / 2 = 1; overall over moved axes
    np.testing.assert_allclose(r.per_axis, [3.0, 0.0, 1.0])
    assert r.status == (OK, NO_MOTION, OK)
    assert r.overall == pytest.approx(2.0)
    assert r.degenerate.tolist() == [False, True, False]


def test_eq11_all_axes_moving_is_the_printed_formula() -> None:
    rng = np.random.default_rng(0)
    f, dx = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    printed = np.mean(np.abs(f * dx).sum(axis=0) / np.abs(dx).sum(axis=0))
    assert equivalent_force_imt(f, dx).overall == pytest.approx(printed, rel=1e-12)


def test_eq12_hand_computed_reverse_and_all_reverse() -> None:
    r = equivalent_force_cnt(FORCE, DX)
    # z: effective distance sign(1)*1 + sign(-1)*1 = 0 -> inf
    assert r.per_axis[0] == pytest.approx(3.0)
    assert r.per_axis[1] == 0.0 and np.isinf(r.per_axis[2])
    assert r.status == (OK, NO_MOTION, NO_EFFECTIVE_MOTION)
    assert np.isinf(r.overall)
    # partial reverse motion: x energy 2+2+1 = 5, effective 1+1-0.5 = 1.5
    f = np.array([[2.0, 1.0, 1.0]] * 3)
    dx = np.array([[1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [-0.5, -1.0, 0.0]])
    r = equivalent_force_cnt(f, dx)
    assert r.per_axis[0] == pytest.approx(5.0 / 1.5)
    assert r.status == (OK, NO_EFFECTIVE_MOTION, NO_MOTION)  # y all reverse, z still
    assert not np.any(np.isnan(r.per_axis))
    # motion only while the force is exactly zero: no effective motion
    r = equivalent_force_cnt(np.zeros((2, 3)), np.ones((2, 3)))
    assert r.status == (NO_EFFECTIVE_MOTION,) * 3
    # nothing moves at all
    r = equivalent_force_cnt(np.ones((2, 3)), np.zeros((2, 3)))
    assert r.status == (NO_MOTION,) * 3 and r.overall == 0.0


def test_eq13_hand_computed_and_zero_denominator() -> None:
    assert comfort(3.0, 3.0) == (1.0, False)
    assert comfort(1.0, 3.0).value == pytest.approx(1.0 - (1.0 - 3.0) / (1.0 + 3.0))  # 1.5
    assert comfort(np.inf, 2.0).value == 0.0
    assert comfort(0.0, 0.0) == (1.0, True)
    s = comfort(np.array([3.0, 0.0, 1.0]), np.array([3.0, 0.0, 3.0]))
    np.testing.assert_allclose(s.value, [1.0, 1.0, 1.5])
    assert s.degenerate.tolist() == [False, True, False]
    with pytest.raises(ValueError, match="f_imt"):
        comfort(1.0, np.inf)
    with pytest.raises(ValueError, match="f_cnt"):
        comfort(-1.0, 1.0)


def test_eq14_hand_computed_and_too_few_samples() -> None:
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    f = np.array([[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 4.0, 0.0]])
    vs, ps = smoothness(v, f)
    np.testing.assert_allclose(vs.per_axis, [1.5, 0.0, 0.0])
    assert vs.overall == pytest.approx((1 + 2) / (3 * 2))  # Eq. 14: sum over d and t / 3N
    np.testing.assert_allclose(ps.per_axis, [0.0, 1.5, 0.0])
    assert vs.status == (OK,) * 3
    vs, ps = smoothness(v[:1], f[:1])
    assert vs.overall == 0.0 and ps.status == (TOO_FEW_SAMPLES,) * 3


def test_eq16_hand_computed_and_zero_denominators() -> None:
    assert smoothness_reward(1.0, 1.0, 2.0, 2.0) == (1.0, False)
    assert smoothness_reward(2.0, 1.0, 1.0, 1.0).value == pytest.approx(1 - 0.5 * (1 / 3))
    assert smoothness_reward(0.0, 0.0, 0.0, 0.0) == (1.0, True)  # zero force change too
    assert smoothness_reward(0.0, 0.0, 1.0, 3.0).value == pytest.approx(1.25)
    assert smoothness_reward(0.0, 0.0, 1.0, 3.0).degenerate is True
    with pytest.raises(ValueError, match="p_imt"):
        smoothness_reward(1.0, 1.0, 1.0, -1.0)


def test_input_validation() -> None:
    with pytest.raises(ValueError, match=r"force must have shape \(N, 3\)"):
        equivalent_force_imt(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="same shape"):
        equivalent_force_imt(np.zeros((3, 3)), np.zeros((4, 3)))
    bad = np.zeros((3, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="row 1"):
        smoothness(bad, np.zeros((3, 3)))


# ----------------------------------------------------------------------------- extract_skill
def _demo(n: int, fs: float, seed: int, demo_id: str = "") -> Demonstration:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    sign = np.array([1.0, -1.0, 1.0])
    force = sign * (5.0 + 3.0 * np.sin(2 * np.pi * 0.3 * t[:, None] + rng.uniform(0, 6, 3)))
    velocity = 0.002 * force  # admittance-like follower: always moves with the force
    return Demonstration(t=t, force=force, velocity=velocity, meta={"demo_id": demo_id})


def test_extract_skill_pools_demos_and_equals_hand_formula() -> None:
    demos = [_demo(200, 20.0, 0, "a"), _demo(120, 20.0, 1, "b")]
    crit = extract_skill(demos, 0.05)
    f = np.concatenate([d.force for d in demos])
    v = np.concatenate([d.velocity for d in demos])
    dx = v * 0.05
    np.testing.assert_allclose(crit.f_imt_n, np.abs(f * dx).sum(0) / np.abs(dx).sum(0), rtol=1e-12)
    diffs_v = np.concatenate([np.abs(np.diff(d.velocity, axis=0)) for d in demos])
    np.testing.assert_allclose(crit.v_imt_m_s, diffs_v.mean(0), rtol=1e-12)
    assert crit.n_demos == 2 and crit.n_cycles == 320 and crit.dt_s == 0.05
    assert crit.v_imt_overall_m_s == pytest.approx(crit.v_imt_m_s.mean())


def test_extract_skill_resamples_faster_demos_to_the_cycle() -> None:
    fast = _demo(1000, 100.0, 3)  # 100 Hz -> 20 Hz: block means of 5
    crit = extract_skill([fast], 0.05)
    blocks_f = fast.force.reshape(200, 5, 3).mean(1)
    blocks_v = fast.velocity.reshape(200, 5, 3).mean(1)
    same = extract_skill([Demonstration(t=np.arange(200) * 0.05, force=blocks_f, velocity=blocks_v)], 0.05)
    assert crit.equals(same, atol=1e-12)


def test_resample_non_integer_ratio_is_cycle_mean() -> None:
    t = np.arange(10) * 0.02  # 50 Hz, cycle 0.05 s = 2.5 samples
    x = np.arange(10, dtype=float)[:, None]
    got = resample_to_cycle(t, x, 0.05)
    # cycle 0: samples 0, 1 and half of 2 -> (0 + 1 + 0.5 * 2) / 2.5
    assert got.shape == (4, 1)
    assert got[0, 0] == pytest.approx((0 + 1 + 1.0) / 2.5)
    with pytest.raises(ValueError, match="upsample"):
        resample_to_cycle(t, x, 0.01)


def test_extract_skill_errors_name_the_demo() -> None:
    with pytest.raises(ValueError, match="at least one"):
        extract_skill([], 0.05)
    with pytest.raises(ValueError, match="demonstration short"):
        extract_skill([_demo(3, 20.0, 0, "short")], 0.5)
    with pytest.raises(ValueError, match="dt_s"):
        extract_skill([_demo(30, 20.0, 0)], 0.0)


def test_criteria_round_trip_and_validation() -> None:
    crit = extract_skill([_demo(100, 20.0, 5)], 0.05)
    again = SkillCriteria.from_dict(json.loads(json.dumps(crit.to_dict())))
    assert again.equals(crit)
    d = crit.to_dict()
    with pytest.raises(ValueError, match="missing field"):
        SkillCriteria.from_dict({k: v for k, v in d.items() if k != "p_imt_n"})
    with pytest.raises(ValueError, match="format"):
        SkillCriteria.from_dict({**d, "format": "x"})
    with pytest.raises(ValueError, match="f_imt_n must have 3 values"):
        SkillCriteria.from_dict({**d, "f_imt_n": [1.0, 2.0]})
    with pytest.raises(ValueError, match="v_imt_m_s must be finite"):
        SkillCriteria.from_dict({**d, "v_imt_m_s": [1.0, -2.0, 0.0]})


def test_score_trial_of_the_demo_itself_is_one_and_one() -> None:
    demo = _demo(300, 20.0, 7)
    crit = extract_skill([demo], 0.05)
    s = score_trial(demo.force, demo.velocity, crit)
    assert s.comfort == pytest.approx(1.0) and s.smoothness == pytest.approx(1.0)
    np.testing.assert_allclose(s.comfort_axes, 1.0)
    np.testing.assert_allclose(s.smoothness_axes, 1.0)
    assert s.aligned_fraction == 1.0
    # half the force for the same motion: more comfortable (R_F = 2 * 1 / (0.5 + 1) = 4/3)
    s2 = score_trial(demo.force * 0.5, demo.velocity, crit)
    assert s2.comfort == pytest.approx(4 / 3)
    json.dumps(s2.to_dict())


def test_score_trial_single_cycle_is_neutral() -> None:
    crit = extract_skill([_demo(100, 20.0, 5)], 0.05)
    s = score_trial(np.array([[1.0, -1.0, 1.0]]), np.array([[0.01, -0.01, 0.0]]), crit)
    assert s.smoothness == 1.0 and s.smoothness_axes.tolist() == [1.0, 1.0, 1.0]
    assert s.f_cnt.status[2] == NO_MOTION and s.comfort_axes[2] == 1.0

"""Expert reward (Eq. 17-18): penalty rule, demonstration scores 2, stepping == batch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.data.demos import Demonstration
from myocollab.skill.criteria import SkillCriteria, extract_skill
from myocollab.skill.reward import (
    REWARD_WEIGHTS,
    ExpertReward,
    RewardTerms,
    expert_reward_terms_trace,
    expert_reward_trace,
)


def _demo(n: int, seed: int) -> Demonstration:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.05
    sign = np.array([1.0, -1.0, 1.0])
    force = sign * (5.0 + 3.0 * np.sin(2 * np.pi * 0.3 * t[:, None] + rng.uniform(0, 6, 3)))
    force = force + rng.normal(0, 0.2, size=force.shape) * sign
    return Demonstration(t=t, force=force, velocity=0.002 * force)


def _crit(f_imt: float = 5.0, v_imt: float = 0.001, p_imt: float = 0.5) -> SkillCriteria:
    return SkillCriteria(
        f_imt_n=np.full(3, f_imt), v_imt_m_s=np.full(3, v_imt), p_imt_n=np.full(3, p_imt),
        f_imt_overall_n=f_imt, v_imt_overall_m_s=v_imt, p_imt_overall_n=p_imt,
        n_demos=1, n_cycles=10, dt_s=0.05,
    )


def test_demonstration_scores_two_against_its_own_criteria() -> None:
    demo = _demo(200, 0)
    crit = extract_skill([demo], 0.05)
    rew = ExpertReward(crit, window_cycles=200)
    for f, v in zip(demo.force, demo.velocity, strict=True):
        terms = rew.step(f, v)
    # the window now covers the whole demonstration: F_cnt = F_imt, V_cnt = V_imt, P_cnt = P_imt
    np.testing.assert_allclose(terms.total_axes, 2.0, rtol=1e-12)
    assert terms.total == pytest.approx(2.0)
    # with the default 1 s window the per-cycle reward scatters around 2
    trace = expert_reward_trace(demo.force, demo.velocity, crit)
    assert abs(trace[19:].mean() - 2.0) < 0.1


def test_penalty_exactly_when_v_times_f_not_positive() -> None:
    rew = ExpertReward(_crit(), r_a=2.0)
    terms = rew.step(np.array([1.0, -1.0, 0.0]), np.array([0.01, 0.01, 0.01]))
    np.testing.assert_array_equal(terms.penalty, [0.0, 2.0, 2.0])
    terms = rew.step(np.array([1.0, -1.0, 3.0]), np.array([0.01, -0.01, 0.0]))
    np.testing.assert_array_equal(terms.penalty, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(terms.total_axes, terms.comfort + terms.smoothness - terms.penalty)
    assert terms.total == pytest.approx(terms.total_axes.mean())


def test_first_step_hand_computed() -> None:
    # one cycle: F_cnt = |F dx| / |dx| = |F| = 5 = F_imt -> R_F = 1; R_V neutral 1 (no change yet)
    rew = ExpertReward(_crit(f_imt=5.0))
    terms = rew.step(np.array([5.0, 5.0, -10.0]), np.array([0.01, 0.01, -0.01]))
    np.testing.assert_allclose(terms.comfort, [1.0, 1.0, 2 * 5 / 15])
    np.testing.assert_allclose(terms.smoothness, 1.0)
    assert terms.degenerate.tolist() == [True, True, True]  # smoothness had no evidence
    # second cycle: |dV| = 0.002 on x, v_imt = 0.001 -> (0.002-0.001)/(0.003) ; |dF| = 0 vs 0.5 -> -1
    terms = rew.step(np.array([5.0, 5.0, -10.0]), np.array([0.012, 0.01, -0.01]))
    rv_x = 1 - 0.5 * (0.001 / 0.003) - 0.5 * (-1.0)
    assert terms.smoothness[0] == pytest.approx(rv_x)
    assert terms.smoothness[1] == pytest.approx(1 - 0.5 * (-1.0) - 0.5 * (-1.0))


def test_no_motion_and_reverse_motion_in_window() -> None:
    rew = ExpertReward(_crit())
    terms = rew.step(np.array([3.0, 3.0, 3.0]), np.zeros(3))
    np.testing.assert_array_equal(terms.comfort, 1.0)  # no motion: neutral comfort
    np.testing.assert_array_equal(terms.penalty, 2.0)  # ... but C2 is violated
    rew.reset()
    terms = rew.step(np.array([3.0, 3.0, 3.0]), np.array([-0.01, -0.01, -0.01]))
    np.testing.assert_array_equal(terms.comfort, 0.0)  # all reverse: F_cnt = inf
    assert np.all(np.isfinite(terms.total_axes))


def test_as_dict_is_weighted_sum() -> None:
    rew = ExpertReward(_crit())
    rng = np.random.default_rng(2)
    for _ in range(30):
        terms = rew.step(rng.normal(size=3), rng.normal(scale=0.01, size=3))
    d = terms.as_dict()
    assert isinstance(terms, RewardTerms)
    assert d["total"] == pytest.approx(sum(REWARD_WEIGHTS[k] * d[k] for k in REWARD_WEIGHTS))


def test_reset_restarts_the_window() -> None:
    demo = _demo(40, 3)
    rew = ExpertReward(_crit())
    first = [rew.step(f, v).total for f, v in zip(demo.force, demo.velocity, strict=True)]
    rew.reset()
    again = [rew.step(f, v).total for f, v in zip(demo.force, demo.velocity, strict=True)]
    assert first == again


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    window=st.integers(2, 25),
    t_len=st.integers(1, 60),
    zero_frac=st.floats(0.0, 0.8),
)
def test_trace_equals_stepping(seed: int, window: int, t_len: int, zero_frac: float) -> None:
    rng = np.random.default_rng(seed)
    f = rng.normal(0, 5, size=(t_len, 3))
    v = rng.normal(0, 0.01, size=(t_len, 3))
    # exact zeros exercise the no-motion / zero-force / zero-change rules
    v[rng.random((t_len, 3)) < zero_frac] = 0.0
    f[rng.random((t_len, 3)) < zero_frac / 2] = 0.0
    crit = _crit(f_imt=float(rng.uniform(0, 5)), v_imt=float(rng.choice([0.0, 0.002])),
                 p_imt=float(rng.choice([0.0, 1.0])))
    rew = ExpertReward(crit, window_cycles=window)
    steps = [rew.step(f[i], v[i]) for i in range(t_len)]
    batch = expert_reward_terms_trace(f, v, crit, window_cycles=window)
    for name in ("comfort", "smoothness", "penalty", "total_axes"):
        np.testing.assert_allclose(batch[name], np.array([getattr(s, name) for s in steps]), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(batch["degenerate"], np.array([s.degenerate for s in steps]))
    np.testing.assert_allclose(expert_reward_trace(f, v, crit, window_cycles=window), batch["total_axes"])


def test_errors() -> None:
    crit = _crit()
    with pytest.raises(ValueError, match="window_cycles"):
        ExpertReward(crit, window_cycles=1)
    with pytest.raises(ValueError, match="r_a"):
        ExpertReward(crit, r_a=-1.0)
    with pytest.raises(ValueError, match="extracted at"):
        ExpertReward(crit, dt_s=0.01)
    with pytest.raises(TypeError, match="SkillCriteria"):
        ExpertReward({"f": 1}, dt_s=0.05)  # type: ignore[arg-type]
    rew = ExpertReward(crit)
    with pytest.raises(ValueError, match="shape"):
        rew.step(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        rew.step(np.array([np.nan, 0, 0]), np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        expert_reward_trace(np.zeros((4, 3)), np.zeros((5, 3)), crit)
    assert expert_reward_trace(np.zeros((0, 3)), np.zeros((0, 3)), crit).shape == (0, 3)

"""Expert reward (Eq. 17-18): penalty rule, demonstration scores 2, stepping == batch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from myocollab.data.demos import Demonstration
from myocollab.skill.criteria import SkillCriteria, extract_skill
from myocollab.skill.reward import (
    PAPER_READING,
    REWARD_WEIGHTS,
    SLIDING20_READING,
    ExpertReward,
    RewardReading,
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
    for reading in (RewardReading(window_cycles=200, pooled_axes=False), PAPER_READING):
        rew = ExpertReward(crit, reading)
        for f, v in zip(demo.force, demo.velocity, strict=True):
            terms = rew.step(f, v)
        # the sums now cover the whole demonstration: F_cnt = F_imt, V_cnt = V_imt, P_cnt = P_imt
        np.testing.assert_allclose(terms.total_axes, 2.0, rtol=1e-12)
        assert terms.total == pytest.approx(2.0)
    # with the 1 s window the per-cycle reward scatters around 2
    trace = expert_reward_trace(demo.force, demo.velocity, crit, SLIDING20_READING)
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
    rew = ExpertReward(_crit(f_imt=5.0), SLIDING20_READING)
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
    rew = ExpertReward(_crit(), SLIDING20_READING)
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


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    window=st.integers(2, 25),
    t_len=st.integers(1, 60),
    zero_frac=st.floats(0.0, 0.8),
    pooled=st.booleans(),
)
def test_trace_equals_stepping(seed: int, window: int, t_len: int, zero_frac: float, pooled: bool) -> None:
    """Stepping equals the batch trace for windows 2..24, the cumulative reading (25), pooled or not."""
    rng = np.random.default_rng(seed)
    f = rng.normal(0, 5, size=(t_len, 3))
    v = rng.normal(0, 0.01, size=(t_len, 3))
    # exact zeros exercise the no-motion / zero-force / zero-change rules
    v[rng.random((t_len, 3)) < zero_frac] = 0.0
    f[rng.random((t_len, 3)) < zero_frac / 2] = 0.0
    crit = _crit(f_imt=float(rng.uniform(0, 5)), v_imt=float(rng.choice([0.0, 0.002])),
                 p_imt=float(rng.choice([0.0, 1.0])))
    reading = RewardReading(window_cycles=None if window == 25 else window, pooled_axes=pooled)
    rew = ExpertReward(crit, reading)
    steps = [rew.step(f[i], v[i]) for i in range(t_len)]
    batch = expert_reward_terms_trace(f, v, crit, reading)
    for name in ("comfort", "smoothness", "penalty", "total_axes"):
        np.testing.assert_allclose(batch[name], np.array([getattr(s, name) for s in steps]), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(batch["degenerate"], np.array([s.degenerate for s in steps]))
    np.testing.assert_allclose(expert_reward_trace(f, v, crit, reading), batch["total_axes"])


def test_errors() -> None:
    crit = _crit()
    with pytest.raises(ValueError, match="window_cycles"):
        ExpertReward(crit, window_cycles=1)
    with pytest.raises(ValueError, match="window_cycles"):
        RewardReading(window_cycles=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown RewardReading"):
        RewardReading.from_json({"window": 3})
    with pytest.raises(TypeError, match="RewardReading"):
        ExpertReward(crit, {"window_cycles": 3})  # type: ignore[arg-type]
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


def test_cumulative_pooled_hand_computed() -> None:
    """PAPER_READING: Eq. 12 per axis, averaged over the axes that moved; R_V from the axis means."""
    crit = _crit(f_imt=4.0, v_imt=0.001, p_imt=0.5)
    rew = ExpertReward(crit)  # the default is the paper reading: trial so far, axes pooled
    assert rew.reading == PAPER_READING and rew.window_cycles is None
    # cycle 1: only x moves (F = 2: ratio 2); y and z hold still and are left out of the mean
    t1 = rew.step(np.array([2.0, 3.0, 1.0]), np.array([0.01, 0.0, 0.0]))
    # F_cnt = 2, R_F = 2*4/(2+4)
    np.testing.assert_allclose(t1.comfort, 8.0 / 6.0)
    np.testing.assert_allclose(t1.smoothness, 1.0)  # one cycle: no change yet, neutral
    np.testing.assert_array_equal(t1.penalty, [0.0, 2.0, 2.0])
    # cycle 2: x at F=6 (x sums: energy 2*.0005+6*.0005, dist .001 -> ratio 4); y moves with F=3
    t2 = rew.step(np.array([6.0, 3.0, 1.0]), np.array([0.01, 0.01, 0.0]))
    f_cnt = (4.0 + 3.0) / 2  # mean over the two axes that moved
    np.testing.assert_allclose(t2.comfort, 2 * 4.0 / (f_cnt + 4.0))
    v_cnt = (0.0 + 0.01 + 0.0) / 3  # |dV| summed over axes / (3 * one change)
    p_cnt = (4.0 + 0.0 + 0.0) / 3
    rv = 1 - 0.5 * (v_cnt - 0.001) / (v_cnt + 0.001) - 0.5 * (p_cnt - 0.5) / (p_cnt + 0.5)
    np.testing.assert_allclose(t2.smoothness, rv)
    np.testing.assert_array_equal(t2.penalty, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(t2.total_axes, t2.comfort + t2.smoothness - t2.penalty)


def test_window_drops_old_cycles() -> None:
    """A 2-cycle window forgets the first cycle: after three steps only cycles 2-3 count."""
    crit = _crit(f_imt=4.0)
    reading = RewardReading(window_cycles=2, pooled_axes=False)
    rew = ExpertReward(crit, reading)
    rew.step(np.array([100.0, 1.0, 1.0]), np.array([0.01, 0.01, 0.01]))
    rew.step(np.array([4.0, 1.0, 1.0]), np.array([0.01, 0.01, 0.01]))
    t3 = rew.step(np.array([4.0, 1.0, 1.0]), np.array([0.01, 0.01, 0.01]))
    assert t3.comfort[0] == pytest.approx(1.0)  # F_cnt = 4 = F_imt once the 100 N cycle left
    fresh = ExpertReward(crit, reading)
    fresh.step(np.array([4.0, 1.0, 1.0]), np.array([0.01, 0.01, 0.01]))
    t_ref = fresh.step(np.array([4.0, 1.0, 1.0]), np.array([0.01, 0.01, 0.01]))
    np.testing.assert_allclose(t3.total_axes, t_ref.total_axes, rtol=1e-12)


def test_reading_parse_from_command_line_words() -> None:
    assert RewardReading.parse("cumulative") == PAPER_READING
    assert RewardReading.parse("20", per_axis=True) == SLIDING20_READING
    with pytest.raises(ValueError, match="'abc'"):
        RewardReading.parse("abc")
    with pytest.raises(ValueError, match=">= 2"):
        RewardReading.parse("1")


def test_reading_json_round_trip() -> None:
    for r in (PAPER_READING, SLIDING20_READING, RewardReading(window_cycles=7, pooled_axes=True, r_a=3.0)):
        assert RewardReading.from_json(r.to_json()) == r
    assert PAPER_READING.name == "cumulative-pooled"
    assert SLIDING20_READING.name == "window20-per-axis"


def _numpy_step_reference(crit: SkillCriteria, reading: RewardReading, f: np.ndarray, v: np.ndarray) -> list[dict]:
    """The reward by its numpy definition, cycle by cycle: ``_contributions`` into running sums (a
    ring summed in order for a window) and ``_terms`` of them (the step before the compiled kernel)."""
    from myocollab.skill.reward import _contributions, _terms

    w = reading.window_cycles
    ring = np.zeros((w or 1, 5, 3))
    sums = np.zeros((5, 3))
    out = []
    for n in range(f.shape[0]):
        row = np.empty((5, 3))
        row[0], row[1], row[2] = _contributions(f[n], v[n], 0.05)
        row[3] = np.abs(v[n] - v[n - 1]) if n else 0.0
        row[4] = np.abs(f[n] - f[n - 1]) if n else 0.0
        if w is None:
            sums += row
        else:
            ring[n % w] = row
            sums = ring.sum(axis=0)
            sums[3:] -= ring[(n + 1) % w if n + 1 >= w else 0, 3:]
        k = n + 1 if w is None else min(n + 1, w)
        rf, rv, pen, deg = _terms(sums[0], sums[1], np.rint(sums[2]), sums[3], sums[4], np.asarray(k - 1),
                                  v[n] * f[n] > 0, crit, reading)
        tot = rf + rv - pen
        out.append({"comfort": np.array(rf), "smoothness": np.array(rv), "penalty": pen, "total_axes": tot,
                    "degenerate": np.array(deg), "total": float(tot.sum()) / 3.0})
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    window=st.sampled_from([None, 2, 3, 7, 20]),
    t_len=st.integers(1, 50),
    zero_frac=st.floats(0.0, 0.9),
    pooled=st.booleans(),
    r_a=st.sampled_from([0.0, 2.0, 3.5]),
)
def test_compiled_step_equals_the_numpy_definition_bit_for_bit(
    seed: int, window: int | None, t_len: int, zero_frac: float, pooled: bool, r_a: float
) -> None:
    """The compiled ExpertReward.step (issue 14) gives every term of ``_terms`` on the running sums
    exactly, zero-denominator rules included (no motion, opposing motion, zero criteria), and the
    cumulative reading equals the batch trace to 1e-12 (the same additions in the same order)."""
    rng = np.random.default_rng(seed)
    f = rng.normal(0, 5, size=(t_len, 3))
    v = rng.normal(0, 0.01, size=(t_len, 3))
    v[rng.random((t_len, 3)) < zero_frac] = 0.0
    f[rng.random((t_len, 3)) < zero_frac / 2] = 0.0
    if seed % 3 == 0:
        v = -np.abs(v) * np.sign(f)  # motion against the force: F_cnt = inf, R_F = 0
    crit = _crit(f_imt=float(rng.choice([0.0, 4.0])), v_imt=float(rng.choice([0.0, 0.002])),
                 p_imt=float(rng.choice([0.0, 1.0])))
    reading = RewardReading(window_cycles=window, pooled_axes=pooled, r_a=r_a)
    rew = ExpertReward(crit, reading)
    got = [rew.step(f[i], v[i]) for i in range(t_len)]
    ref = _numpy_step_reference(crit, reading, f, v)
    for g, r in zip(got, ref, strict=True):
        for name in ("comfort", "smoothness", "penalty", "total_axes", "degenerate"):
            np.testing.assert_array_equal(getattr(g, name), r[name])
        assert g.total == r["total"]
        assert g.as_dict() == {k: float(np.mean(r[k])) for k in ("comfort", "smoothness", "penalty")} | {"total": r["total"]}
    if window is None:
        batch = expert_reward_terms_trace(f, v, crit, reading)
        np.testing.assert_allclose(batch["total_axes"], np.array([g.total_axes for g in got]), rtol=1e-12, atol=1e-12)

"""The expert reward (paper Sec. 3.2, Eq. 17-18), online and in batch.

Per axis d and control cycle t, over a sliding window of the last ``window_cycles`` cycles:

* comfort ``R_F[d]`` = Eq. 13 with ``F_cnt[d]`` from Eq. 12 over the window and the
  demonstrations' per-axis ``F_imt[d]``;
* smoothness ``R_V[d]`` = Eq. 16 with ``V_cnt[d]``, ``P_cnt[d]`` from Eq. 15 over the window
  and the per-axis ``V_imt[d]``, ``P_imt[d]``;
* penalty ``R_a`` when ``V_d[t] * F_d[t] <= 0`` (constraint C2 of Eq. 17 violated);
* ``total_axes[d] = R_F[d] + R_V[d] - penalty[d]`` (Eq. 18 per axis), ``total`` = their mean.

Neutral values when the window holds no evidence: an axis with no motion in the window gets
``R_F = 1`` (Eq. 12 is 0/0 and the penalty already covers a robot that does not follow), and
``R_V = 1`` until the window holds two cycles. An axis with motion but no effective motion
(net motion against the force) gets ``R_F = 0`` (``F_cnt = inf``). See
:mod:`myocollab.skill.criteria` for every zero-denominator rule.

How a demonstration scores against its own criteria: with a window covering the whole
demonstration, ``F_cnt = F_imt`` (when the force never opposes the motion), ``V_cnt = V_imt``
and ``P_cnt = P_imt``, so ``R_F = R_V = 1`` and the reward is exactly 2 at the last cycle
(the paper's "reward value of the expert demonstration is 2"). With a shorter window the
per-cycle values scatter around 2 (local windows differ from the pooled criteria); cycles in
which the demonstrator's force and velocity disagree in sign also take the penalty. The
measured mean for the default window is in ``docs/skill.md``.

Why 20 cycles (1 s at the paper's 50 ms cycle) by default: Eq. 15 needs cycle-to-cycle
changes, and with fewer than ~10 of them one jerk dominates ``V_cnt``; with many more the
reward mostly reflects the past rather than the action just taken (the actor-critic learns
from per-cycle rewards). One second is also well inside one sub-motion of the ~18 s assembly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from myocollab.config import CONTROL_CYCLE_S
from myocollab.skill.criteria import SkillCriteria, _cnt_from_sums, _comfort_value, _force_sums, _rel_diff

__all__ = ["REWARD_WEIGHTS", "ExpertReward", "RewardTerms", "expert_reward_trace", "expert_reward_terms_trace"]

#: Weight of each named term in the scalar reward (habit 6): r = R_F + R_V - penalty.
REWARD_WEIGHTS: dict[str, float] = {"comfort": 1.0, "smoothness": 1.0, "penalty": -1.0}


@dataclass(frozen=True, eq=False)
class RewardTerms:
    """The expert reward of one control cycle.

    Attributes
    ----------
    comfort : ndarray, shape (3,)
        ``R_F`` per axis (Eq. 13), in [0, 2].
    smoothness : ndarray, shape (3,)
        ``R_V`` per axis (Eq. 16), in [0, 2].
    penalty : ndarray, shape (3,)
        ``R_a`` where ``V_d * F_d <= 0``, else 0 (Eq. 17 C2 / Eq. 18); positive numbers.
    total_axes : ndarray, shape (3,)
        Eq. 18 per axis: ``comfort + smoothness - penalty``.
    total : float
        Mean of ``total_axes``: the scalar reward.
    degenerate : ndarray of bool, shape (3,)
        True where a zero-denominator or no-evidence rule set the comfort or smoothness.
    """

    comfort: np.ndarray
    smoothness: np.ndarray
    penalty: np.ndarray
    total_axes: np.ndarray
    total: float
    degenerate: np.ndarray

    def as_dict(self) -> dict[str, float]:
        """Named terms (axis means) and ``total``; ``total = sum(REWARD_WEIGHTS[k] * terms[k])``."""
        terms = {
            "comfort": float(np.mean(self.comfort)),
            "smoothness": float(np.mean(self.smoothness)),
            "penalty": float(np.mean(self.penalty)),
        }
        return {**terms, "total": self.total}


def _check_args(criteria: SkillCriteria, window_cycles: int, r_a: float, dt_s: float) -> None:
    if not isinstance(criteria, SkillCriteria):
        raise TypeError(f"criteria must be a SkillCriteria, got {type(criteria).__name__}")
    if int(window_cycles) != window_cycles or window_cycles < 2:
        raise ValueError(f"window_cycles must be an integer >= 2, got {window_cycles}")
    if not (np.isfinite(r_a) and r_a >= 0):
        raise ValueError(f"r_a must be finite and >= 0, got {r_a}")
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if abs(dt_s - criteria.dt_s) > 1e-6 * criteria.dt_s:
        raise ValueError(
            f"dt_s={dt_s:g} s differs from the cycle the criteria were extracted at "
            f"({criteria.dt_s:g} s); Eq. 14-16 compare per-cycle changes, extract them at {dt_s:g} s"
        )


def _terms(
    energy: np.ndarray,
    effective: np.ndarray,
    n_move: np.ndarray,
    dv_mean: np.ndarray,
    dp_mean: np.ndarray,
    n_diff: np.ndarray | np.integer,
    aligned: np.ndarray,
    criteria: SkillCriteria,
    r_a: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Comfort, smoothness, penalty, degenerate from window sums (any leading shape, last axis 3).

    Uses the helpers behind :func:`~myocollab.skill.criteria.equivalent_force_cnt`, ``comfort``
    and ``smoothness_reward`` (Eq. 12, 13, 16), so the rules are written once.
    """
    moved = n_move > 0
    good = moved & (effective > 0)
    rf, rf_zero = _comfort_value(_cnt_from_sums(energy, effective, n_move), criteria.f_imt_n)
    rf = np.where(moved, rf, 1.0)  # no motion in the window: no evidence, neutral comfort
    hv, zv = _rel_diff(dv_mean, criteria.v_imt_m_s)
    hp, zp = _rel_diff(dp_mean, criteria.p_imt_n)
    have = n_diff > 0
    rv = np.where(have, 1.0 - 0.5 * hv - 0.5 * hp, 1.0)  # < 2 cycles: neutral smoothness
    penalty = np.where(aligned, 0.0, float(r_a))
    degenerate = ~good | rf_zero | ~have | zv | zp
    return rf, rv, penalty, degenerate


class ExpertReward:
    """Online expert reward, one :meth:`step` per control cycle.

    Parameters
    ----------
    criteria : SkillCriteria
        From :func:`~myocollab.skill.criteria.extract_skill`, at the same ``dt_s``.
    window_cycles : int
        Length of the sliding window of Eq. 12 and 15, in control cycles (>= 2; default 20,
        i.e. 1 s at 50 ms, see the module docstring).
    r_a : float
        Auxiliary penalty R_a of Eq. 18 (paper: 2).
    dt_s : float
        Control cycle, s (paper: 0.05); must equal ``criteria.dt_s``.
    """

    def __init__(
        self,
        criteria: SkillCriteria,
        window_cycles: int = 20,
        r_a: float = 2.0,
        dt_s: float = CONTROL_CYCLE_S,
    ) -> None:
        _check_args(criteria, window_cycles, r_a, dt_s)
        self.criteria = criteria
        self.window_cycles = int(window_cycles)
        self.r_a = float(r_a)
        self.dt_s = float(dt_s)
        self.reset()

    def reset(self) -> None:
        """Empty the window (start of a trial)."""
        self._f = np.zeros((self.window_cycles, 3))
        self._v = np.zeros((self.window_cycles, 3))
        self._n = 0

    @property
    def n_in_window(self) -> int:
        """Cycles currently in the window (<= ``window_cycles``)."""
        return min(self._n, self.window_cycles)

    def step(self, force_n: np.ndarray, velocity_m_s: np.ndarray) -> RewardTerms:
        """Add one cycle and return its reward.

        Parameters
        ----------
        force_n : ndarray, shape (3,), N
            Operator force F_d[t] of this cycle.
        velocity_m_s : ndarray, shape (3,), m/s
            Robot velocity V_d[t] of this cycle (its displacement is ``V * dt_s``).

        Returns
        -------
        RewardTerms
        """
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        v = np.asarray(velocity_m_s, dtype=np.float64).reshape(-1)
        if f.shape != (3,) or v.shape != (3,):
            raise ValueError(f"force_n and velocity_m_s must have shape (3,), got {f.shape} and {v.shape}")
        if not (math.isfinite(f.sum()) and math.isfinite(v.sum())):
            raise ValueError("force_n and velocity_m_s must be finite")
        w = self.window_cycles
        self._f[:-1] = self._f[1:]
        self._v[:-1] = self._v[1:]
        self._f[-1] = f
        self._v[-1] = v
        self._n += 1
        k = min(self._n, w)
        fw = self._f[w - k :]
        vw = self._v[w - k :]
        energy, _, effective, n_move = _force_sums(fw, vw * self.dt_s)
        if k >= 2:
            dv = np.add.reduce(np.abs(vw[1:] - vw[:-1]), axis=0) / (k - 1)
            dp = np.add.reduce(np.abs(fw[1:] - fw[:-1]), axis=0) / (k - 1)
        else:
            dv = dp = np.zeros(3)
        rf, rv, pen, deg = _terms(
            energy, effective, n_move, dv, dp, np.int64(k - 1), v * f > 0, self.criteria, self.r_a
        )
        total_axes = rf + rv - pen
        return RewardTerms(rf, rv, pen, total_axes, float(total_axes.sum()) / 3.0, deg)


def expert_reward_terms_trace(
    force: np.ndarray,
    velocity: np.ndarray,
    criteria: SkillCriteria,
    window_cycles: int = 20,
    r_a: float = 2.0,
    dt_s: float = CONTROL_CYCLE_S,
) -> dict[str, np.ndarray]:
    """Every term of :class:`ExpertReward` for a whole trial, vectorised.

    Parameters
    ----------
    force : ndarray, shape (T, 3), N
    velocity : ndarray, shape (T, 3), m/s
    criteria, window_cycles, r_a, dt_s
        As for :class:`ExpertReward`.

    Returns
    -------
    dict of ndarray, each shape (T, 3)
        ``comfort``, ``smoothness``, ``penalty``, ``total_axes`` and ``degenerate``; row t equals
        ``ExpertReward.step`` at cycle t after a reset (tested to 1e-9).
    """
    _check_args(criteria, window_cycles, r_a, dt_s)
    f = np.asarray(force, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 3 or f.shape != v.shape:
        raise ValueError(f"force and velocity must both have shape (T, 3), got {f.shape} and {v.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
        raise ValueError("force and velocity must be finite")
    t_len = f.shape[0]
    w = int(window_cycles)
    if t_len == 0:
        empty = np.zeros((0, 3))
        return {"comfort": empty, "smoothness": empty, "penalty": empty, "total_axes": empty,
                "degenerate": np.zeros((0, 3), dtype=bool)}
    pad = np.zeros((w - 1, 3))
    fp = np.concatenate([pad, f])
    vp = np.concatenate([pad, v])
    # windows: (T, 3, w) views; ``_force_sums`` sums over the last axis
    energy, _, effective, n_move = _force_sums(
        sliding_window_view(fp, w, axis=0), sliding_window_view(vp, w, axis=0) * dt_s, axis=-1
    )
    dv = np.zeros((t_len, 3))
    dp = np.zeros((t_len, 3))
    dv[1:] = np.abs(np.diff(v, axis=0))
    dp[1:] = np.abs(np.diff(f, axis=0))
    pad2 = np.zeros((w - 2, 3))
    n_diff = np.minimum(np.arange(t_len), w - 1)[:, None] * np.ones((1, 3), dtype=np.int64)
    denom = np.maximum(n_diff, 1)
    dv_mean = sliding_window_view(np.concatenate([pad2, dv]), w - 1, axis=0).sum(axis=-1) / denom
    dp_mean = sliding_window_view(np.concatenate([pad2, dp]), w - 1, axis=0).sum(axis=-1) / denom
    rf, rv, pen, deg = _terms(energy, effective, n_move, dv_mean, dp_mean, n_diff, v * f > 0, criteria, r_a)
    return {"comfort": rf, "smoothness": rv, "penalty": pen, "total_axes": rf + rv - pen, "degenerate": deg}


def expert_reward_trace(
    force: np.ndarray,
    velocity: np.ndarray,
    criteria: SkillCriteria,
    window_cycles: int = 20,
    r_a: float = 2.0,
    dt_s: float = CONTROL_CYCLE_S,
) -> np.ndarray:
    """Per-axis expert reward (Eq. 18) of a whole trial, shape (T, 3); equals stepping.

    The scalar reward of cycle t is ``expert_reward_trace(...)[t].mean()``.
    """
    return expert_reward_terms_trace(force, velocity, criteria, window_cycles, r_a, dt_s)["total_axes"]

"""The expert reward (paper Sec. 3.2, Eq. 17-18), online and in batch.

Per control cycle t and axis d the reward is Eq. 18,
``total_axes[d] = R_F + R_V - penalty[d]``, with

* comfort ``R_F`` = Eq. 13 with ``F_cnt`` from Eq. 12 against the demonstrations' ``F_imt``;
* smoothness ``R_V`` = Eq. 16 with ``V_cnt``, ``P_cnt`` from Eq. 15 against ``V_imt``, ``P_imt``;
* penalty ``R_a`` when ``V_d[t] * F_d[t] <= 0`` (constraint C2 of Eq. 17 violated).

``total`` is the mean of ``total_axes`` over the three axes.

**Which samples Eq. 12 and 15 run over** is the paper's silence that matters; a
:class:`RewardReading` names the choice, and every artefact that depends on it records it:

* ``RewardReading()`` (the default, :data:`PAPER_READING`): "T is the number of samples" read as
  the trial so far (``window_cycles=None``: cumulative sums from the reset), and the three axes
  averaged as Eq. 12 and 15 print them (``pooled_axes=True``: ``F_cnt`` is the mean of the
  per-axis ratios over the axes that moved, ``V_cnt``/``P_cnt`` the means over axes, compared
  with the overall ``F_imt``, ``V_imt``, ``P_imt``), so ``R_F`` and ``R_V`` are shared by the axes
  and only the penalty is per axis. Table 4 scores whole trials the same way
  (:func:`~myocollab.skill.criteria.score_trial`).
* ``RewardReading(window_cycles=20, pooled_axes=False)`` (:data:`SLIDING20_READING`): our first
  implementation, each axis on its own over the last 20 cycles (1 s). It pays bang-bang motion
  more than a proportional response (``docs/control.md``, the reward probe); kept as an option.

Neutral values when the samples hold no evidence: an axis with no motion gets ``R_F = 1``
(per-axis reading) or is left out of the mean (pooled; ``R_F = 1`` when no axis moved), and
``R_V = 1`` until two cycles are in. An axis with motion but no effective motion (net motion
against the force) has ``F_cnt = inf`` and so ``R_F = 0``. See :mod:`myocollab.skill.criteria`
for every zero-denominator rule.

**Cost.** :class:`ExpertReward` keeps running sums (and, for a window, a ring of per-cycle
contributions to subtract), so a step is O(1) in the trial length. The batch form
:func:`expert_reward_terms_trace` gives the same numbers from cumulative sums (tested to 1e-9).

How a demonstration scores against its own criteria: over the whole demonstration
``F_cnt = F_imt`` (when the force never opposes the motion), ``V_cnt = V_imt`` and
``P_cnt = P_imt``, so ``R_F = R_V = 1`` and the reward is exactly 2 at the last cycle (the
paper's "reward value of the expert demonstration is 2").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from myocollab.config import CONTROL_CYCLE_S
from myocollab.jit import kernel
from myocollab.skill.criteria import SkillCriteria, _cnt_from_sums, _comfort_value, _rel_diff

__all__ = [
    "PAPER_READING",
    "REWARD_WEIGHTS",
    "SLIDING20_READING",
    "ExpertReward",
    "RewardReading",
    "RewardTerms",
    "expert_reward_terms_trace",
    "expert_reward_trace",
]

_F64 = np.dtype(np.float64)

#: Weight of each named term in the scalar reward (habit 6): r = R_F + R_V - penalty.
REWARD_WEIGHTS: dict[str, float] = {"comfort": 1.0, "smoothness": 1.0, "penalty": -1.0}


@dataclass(frozen=True)
class RewardReading:
    """How Eq. 12-18 are read during a trial (the paper leaves the span of the sums open).

    Attributes
    ----------
    window_cycles : int or None
        ``None``: Eq. 12 and 15 over the trial so far (cumulative). An integer ``>= 2``: over the
        last ``window_cycles`` control cycles.
    pooled_axes : bool
        True: ``F_cnt``, ``V_cnt``, ``P_cnt`` averaged over the axes as Eq. 12 and 15 print
        them (one ``R_F``, one ``R_V`` shared by the axes). False: each axis against its own
        per-axis criteria.
    r_a : float
        Auxiliary penalty R_a of Eq. 18 (paper: 2).
    """

    window_cycles: int | None = None
    pooled_axes: bool = True
    r_a: float = 2.0

    def __post_init__(self) -> None:
        w = self.window_cycles
        if w is not None and (isinstance(w, bool) or int(w) != w or w < 2):
            raise ValueError(f"window_cycles must be None (the trial so far) or an integer >= 2, got {w}")
        if w is not None:
            object.__setattr__(self, "window_cycles", int(w))
        if not (math.isfinite(self.r_a) and self.r_a >= 0):
            raise ValueError(f"r_a must be finite and >= 0, got {self.r_a}")

    @property
    def name(self) -> str:
        """Short label, e.g. ``cumulative-pooled`` or ``window20-per-axis``."""
        span = "cumulative" if self.window_cycles is None else f"window{self.window_cycles}"
        return f"{span}-{'pooled' if self.pooled_axes else 'per-axis'}"

    @classmethod
    def parse(cls, window: str, per_axis: bool = False, r_a: float = 2.0) -> RewardReading:
        """From command-line words: ``window`` is ``"cumulative"`` or a number of cycles.

        Raises ``ValueError`` naming the bad value.
        """
        if window.strip().lower() == "cumulative":
            w: int | None = None
        else:
            try:
                w = int(window)
            except ValueError:
                raise ValueError(f"window must be 'cumulative' or a whole number of cycles >= 2, got {window!r}") from None
        return cls(window_cycles=w, pooled_axes=not per_axis, r_a=r_a)

    def to_json(self) -> dict[str, Any]:
        """Plain dict (for checkpoints and results)."""
        return {"window_cycles": self.window_cycles, "pooled_axes": self.pooled_axes, "r_a": self.r_a}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> RewardReading:
        """Inverse of :meth:`to_json`; unknown keys are an error naming them."""
        unknown = sorted(set(d) - {"window_cycles", "pooled_axes", "r_a"})
        if unknown:
            raise ValueError(f"unknown RewardReading field(s) {unknown}")
        return cls(**d)


#: The paper as we most plausibly read it: the trial so far, axes averaged (the default).
PAPER_READING = RewardReading()
#: Our first implementation: each axis over a 1 s (20-cycle) sliding window.
SLIDING20_READING = RewardReading(window_cycles=20, pooled_axes=False)


@dataclass(frozen=True, eq=False)
class RewardTerms:
    """The expert reward of one control cycle.

    Attributes
    ----------
    comfort : ndarray, shape (3,)
        ``R_F`` per axis (Eq. 13), in [0, 2] (the same value on every axis when pooled).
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
        return {
            "comfort": _mean3(self.comfort),
            "smoothness": _mean3(self.smoothness),
            "penalty": _mean3(self.penalty),
            "total": self.total,
        }


def _mean3(x: np.ndarray) -> float:
    """``float(np.mean(x))``; for a (3,) array in Python floats, the same sum in the same order
    (numpy adds fewer than 8 elements left to right) divided by 3, at a tenth of the cost."""
    if type(x) is np.ndarray and x.shape == (3,) and x.dtype == _F64:
        a, b, c = x.tolist()
        return (a + b + c) / 3
    return float(np.mean(x))


def _resolve(
    reading: RewardReading | None, window_cycles: int | None | str, r_a: float | None, pooled_axes: bool | None
) -> RewardReading:
    """One :class:`RewardReading` from a reading and/or the individual keyword overrides."""
    base = reading if reading is not None else PAPER_READING
    if not isinstance(base, RewardReading):
        raise TypeError(f"reading must be a RewardReading, got {type(base).__name__}")
    return RewardReading(
        window_cycles=base.window_cycles if window_cycles == "reading" else window_cycles,  # type: ignore[arg-type]
        pooled_axes=base.pooled_axes if pooled_axes is None else bool(pooled_axes),
        r_a=base.r_a if r_a is None else float(r_a),
    )


def _check_args(criteria: SkillCriteria, dt_s: float) -> None:
    if not isinstance(criteria, SkillCriteria):
        raise TypeError(f"criteria must be a SkillCriteria, got {type(criteria).__name__}")
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if abs(dt_s - criteria.dt_s) > 1e-6 * criteria.dt_s:
        raise ValueError(
            f"dt_s={dt_s:g} s differs from the cycle the criteria were extracted at "
            f"({criteria.dt_s:g} s); Eq. 14-16 compare per-cycle changes, extract them at {dt_s:g} s"
        )


def _contributions(f: np.ndarray, v: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-cycle terms of the Eq. 12 sums: ``|F dx|``, ``sign(F dx) |dx|``, ``dx != 0`` (same shape as f)."""
    dx = v * dt_s
    work = f * dx
    return np.abs(work), np.sign(work) * np.abs(dx), (dx != 0).astype(np.float64)


def _terms(
    energy: np.ndarray,
    effective: np.ndarray,
    n_move: np.ndarray,
    dv_sum: np.ndarray,
    dp_sum: np.ndarray,
    n_diff: np.ndarray,
    aligned: np.ndarray,
    criteria: SkillCriteria,
    reading: RewardReading,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Comfort, smoothness, penalty, degenerate from the sums (leading shape ``(...,)``, last axis 3).

    ``n_diff`` has the leading shape (no axis dimension): the cycle-to-cycle changes summed.
    Uses the helpers behind :func:`~myocollab.skill.criteria.equivalent_force_cnt`, ``comfort``
    and ``smoothness_reward`` (Eq. 12, 13, 16), so the rules are written once.
    """
    moved = n_move > 0
    have = (n_diff > 0)[..., None]
    denom = np.maximum(n_diff, 1)[..., None]
    f_cnt = _cnt_from_sums(energy, effective, n_move)
    if reading.pooled_axes:
        n_axes = moved.sum(axis=-1, keepdims=True)
        with np.errstate(invalid="ignore"):
            overall = np.where(n_axes > 0, np.where(moved, f_cnt, 0.0).sum(axis=-1, keepdims=True) / np.maximum(n_axes, 1), 0.0)
        rf, rf_zero = _comfort_value(overall, np.asarray(criteria.f_imt_overall_n))
        rf = np.where(n_axes > 0, rf, 1.0)  # no axis moved: no evidence, neutral comfort
        no_good = ~np.any(moved & (effective > 0), axis=-1, keepdims=True)
        hv, zv = _rel_diff(dv_sum.sum(axis=-1, keepdims=True) / (3.0 * denom), np.asarray(criteria.v_imt_overall_m_s))
        hp, zp = _rel_diff(dp_sum.sum(axis=-1, keepdims=True) / (3.0 * denom), np.asarray(criteria.p_imt_overall_n))
        shape = energy.shape
        rf = np.broadcast_to(rf, shape)
        rv = np.broadcast_to(np.where(have, 1.0 - 0.5 * hv - 0.5 * hp, 1.0), shape)
        degenerate = np.broadcast_to(no_good | rf_zero | ~have | zv | zp, shape)
    else:
        rf, rf_zero = _comfort_value(f_cnt, criteria.f_imt_n)
        rf = np.where(moved, rf, 1.0)  # no motion: no evidence, neutral comfort
        hv, zv = _rel_diff(dv_sum / denom, criteria.v_imt_m_s)
        hp, zp = _rel_diff(dp_sum / denom, criteria.p_imt_n)
        rv = np.where(have, 1.0 - 0.5 * hv - 0.5 * hp, 1.0)  # < 2 cycles: neutral smoothness
        degenerate = ~(moved & (effective > 0)) | rf_zero | ~have | zv | zp
    penalty = np.where(aligned, 0.0, float(reading.r_a))
    return rf, rv, penalty, degenerate


class ExpertReward:
    """Online expert reward, one :meth:`step` per control cycle, O(1) per step.

    Parameters
    ----------
    criteria : SkillCriteria
        From :func:`~myocollab.skill.criteria.extract_skill`, at the same ``dt_s``.
    reading : RewardReading, optional
        Span and axis pooling of Eq. 12-16 and R_a (default :data:`PAPER_READING`).
    window_cycles, r_a, pooled_axes : optional
        Override the corresponding field of ``reading`` (``window_cycles=None`` = cumulative).
    dt_s : float
        Control cycle, s (paper: 0.05); must equal ``criteria.dt_s``.
    """

    def __init__(
        self,
        criteria: SkillCriteria,
        reading: RewardReading | None = None,
        *,
        window_cycles: int | None | str = "reading",
        r_a: float | None = None,
        pooled_axes: bool | None = None,
        dt_s: float = CONTROL_CYCLE_S,
    ) -> None:
        self.reading = _resolve(reading, window_cycles, r_a, pooled_axes)
        _check_args(criteria, dt_s)
        self.criteria = criteria
        self.dt_s = float(dt_s)
        self.reset()

    @property
    def window_cycles(self) -> int | None:
        """The window of Eq. 12 and 15 in cycles (None: the trial so far)."""
        return self.reading.window_cycles

    @property
    def r_a(self) -> float:
        """R_a of Eq. 18."""
        return self.reading.r_a

    def reset(self) -> None:
        """Forget the trial (start of a new one).

        The parameters and the running state live in one flat float64 array (:meth:`kernel_state`)
        so that a step is one compiled call with few arguments (each array argument costs ~0.1-0.2 us).
        """
        w = self.reading.window_cycles
        buf = np.zeros(_PAR_N + _ST_RING + 15 * (w if w is not None else 1))
        c = self.criteria
        par = buf[:_PAR_N]
        par[_PAR_DT], par[_PAR_W] = self.dt_s, 0 if w is None else w
        par[_PAR_POOLED], par[_PAR_RA] = 1.0 if self.reading.pooled_axes else 0.0, float(self.reading.r_a)
        par[_PAR_FO], par[_PAR_VO], par[_PAR_PO] = (
            float(c.f_imt_overall_n), float(c.v_imt_overall_m_s), float(c.p_imt_overall_n))
        par[_PAR_IMT:] = np.array([c.f_imt_n, c.v_imt_m_s, c.p_imt_n], dtype=np.float64).reshape(9)
        self._buf = buf
        self._kernel: Any = _compiled_step()

    def kernel_state(self) -> np.ndarray:
        """The flat array (parameters, then state) :func:`reward_state_step` advances, for a caller
        that fuses the reward into its own compiled step (the environment). Replaced by :meth:`reset`."""
        return self._buf

    @property
    def _n(self) -> int:
        """Cycles added since the reset."""
        return int(self._buf[_PAR_N + _ST_N])

    @property
    def n_in_window(self) -> int:
        """Cycles the sums currently span."""
        w = self.reading.window_cycles
        return self._n if w is None else min(self._n, w)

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
        f, v = force_n, velocity_m_s
        if not (type(f) is np.ndarray and f.dtype == _F64 and f.shape == (3,) and f.flags.c_contiguous):
            f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(-1)
        if not (type(v) is np.ndarray and v.dtype == _F64 and v.shape == (3,) and v.flags.c_contiguous):
            v = np.ascontiguousarray(velocity_m_s, dtype=np.float64).reshape(-1)
        if f.shape != (3,) or v.shape != (3,):
            raise ValueError(f"force_n and velocity_m_s must have shape (3,), got {f.shape} and {v.shape}")
        fx, fy, fz = f.tolist()
        vx, vy, vz = v.tolist()
        if not (math.isfinite(fx + fy + fz) and math.isfinite(vx + vy + vz)):
            raise ValueError("force_n and velocity_m_s must be finite")
        out = np.empty((5, 3))
        total = self._kernel(f, v, self._buf, out)
        return RewardTerms(out[0], out[1], out[2], out[3], total, out[4] != 0.0)


def _compiled_step() -> Any:
    """The compiled :func:`reward_state_step`, called once on dummy state the first time (so
    compiling, or loading it from numba's cache, happens at the first reset, not in a step)."""
    global _WARM
    fn = reward_state_step.compiled()
    if not _WARM:
        buf = np.ones(_PAR_N + _ST_RING + 15)
        buf[_PAR_W] = 0.0
        buf[_PAR_N:] = 0.0
        fn(np.zeros(3), np.zeros(3), buf, np.zeros((5, 3)))
        _WARM = True
    return fn


_WARM = False

# Layout of ExpertReward's flat buffer: parameters (_PAR_*), then the state (_ST_*, from _PAR_N):
# cycles so far, sums (5, 3), previous F and V, ring (w or 1, 5, 3).
_ST_N, _ST_SUMS, _ST_PREV_F, _ST_PREV_V, _ST_RING = 0, 1, 16, 19, 22
# Layout of its parameters: dt_s, window (0: the trial so far), pooled (1/0), R_a, overall F/V/P_imt, imt (3, 3).
_PAR_DT, _PAR_W, _PAR_POOLED, _PAR_RA, _PAR_FO, _PAR_VO, _PAR_PO, _PAR_IMT = 0, 1, 2, 3, 4, 5, 6, 7
_PAR_N = 16


@kernel
def reward_state_step(
    f: np.ndarray, v: np.ndarray, buf: np.ndarray, out: np.ndarray
) -> float:  # pragma: no cover - compiled by numba (tested against expert_reward_terms_trace)
    """:func:`_reward_step_kernel` on the flat buffer of :class:`ExpertReward` (parameters ``_PAR_*``,
    then the state ``_ST_*``); counts the cycle; returns the scalar reward."""
    par = buf[:_PAR_N]
    state = buf[_PAR_N:]
    n = int(state[_ST_N])
    w = int(par[_PAR_W])
    sums = state[_ST_SUMS:_ST_PREV_F].reshape((5, 3))
    ring = state[_ST_RING:].reshape((max(w, 1), 5, 3))
    imt = par[_PAR_IMT:_PAR_IMT + 9].reshape((3, 3))
    total = _reward_step_kernel(
        f, v, par[_PAR_DT], ring, w, n, sums, state[_ST_PREV_F:_ST_PREV_V], state[_ST_PREV_V:_ST_RING],
        par[_PAR_POOLED] != 0.0, par[_PAR_RA], imt, par[_PAR_FO], par[_PAR_VO], par[_PAR_PO], out,
    )
    state[_ST_N] = n + 1
    return total


@kernel
def _reward_step_kernel(
    f: np.ndarray,
    v: np.ndarray,
    dt_s: float,
    ring: np.ndarray,
    w: int,
    n: int,
    sums: np.ndarray,
    prev_f: np.ndarray,
    prev_v: np.ndarray,
    pooled: bool,
    r_a: float,
    imt: np.ndarray,
    f_imt_o: float,
    v_imt_o: float,
    p_imt_o: float,
    out: np.ndarray,
) -> float:  # pragma: no cover - compiled by numba (tested against expert_reward_terms_trace)
    """One :meth:`ExpertReward.step` in a single compiled call; returns the scalar reward.

    The state is updated in place: the per-cycle contributions of :func:`_contributions` (row of
    ``|F dx|``, ``sign(F dx)|dx|``, ``dx != 0``, ``|dV|``, ``|dF|``) go into ``sums`` (5, 3) directly
    (``w == 0``: the trial so far, the same additions in the same order as the batch cumsum) or
    into the ring ``ring`` (w, 5, 3), whose rows are then summed in order (exact zeros stay zero),
    minus the changes before the oldest cycle in the window; ``prev_f``/``prev_v`` receive
    ``f``/``v``. Then ``_terms`` for one cycle, every rule of :func:`_terms` and the criteria
    helpers (``_cnt_from_sums``, ``_comfort_value``, ``_rel_diff``) in scalar form with the same
    operations in the same order. ``imt`` rows: ``F_imt``, ``V_imt``, ``P_imt`` per axis.
    ``out`` (5, 3) receives comfort, smoothness, penalty, total per axis and degenerate (1.0/0.0).
    """
    row = np.empty((5, 3))
    for d in range(3):
        dx = v[d] * dt_s
        work = f[d] * dx
        sg = 1.0 if work > 0.0 else (-1.0 if work < 0.0 else 0.0)
        row[0, d] = abs(work)
        row[1, d] = sg * abs(dx)
        row[2, d] = 1.0 if dx != 0.0 else 0.0
        if n > 0:
            row[3, d] = abs(v[d] - prev_v[d])
            row[4, d] = abs(f[d] - prev_f[d])
        else:
            row[3, d] = 0.0
            row[4, d] = 0.0
    if w == 0:
        for r in range(5):
            for d in range(3):
                sums[r, d] += row[r, d]
        k = n + 1
    else:
        slot = n % w
        for r in range(5):
            for d in range(3):
                ring[slot, r, d] = row[r, d]
        oldest = (n + 1) % w if n + 1 >= w else 0
        for r in range(5):
            for d in range(3):
                acc = ring[0, r, d]
                for i in range(1, w):
                    acc += ring[i, r, d]
                sums[r, d] = acc
        for r in range(3, 5):
            for d in range(3):
                sums[r, d] -= ring[oldest, r, d]
        k = min(n + 1, w)
    for d in range(3):
        prev_f[d] = f[d]
        prev_v[d] = v[d]
    n_diff = k - 1
    have = n_diff > 0
    denom = float(max(n_diff, 1))
    moved = np.empty(3, dtype=np.bool_)
    good = np.empty(3, dtype=np.bool_)
    f_cnt = np.empty(3)
    for d in range(3):
        energy, effective = sums[0, d], sums[1, d]
        moved[d] = np.rint(sums[2, d]) > 0
        good[d] = moved[d] and effective > 0
        if good[d]:
            f_cnt[d] = energy / effective
        elif moved[d]:
            f_cnt[d] = np.inf
        else:
            f_cnt[d] = 0.0
    if pooled:
        n_axes = 0
        acc = 0.0
        for d in range(3):
            if moved[d]:
                n_axes += 1
            acc += f_cnt[d] if moved[d] else 0.0
        overall = acc / max(n_axes, 1) if n_axes > 0 else 0.0
        s_f = overall + f_imt_o
        rf_zero = s_f == 0
        rf = 1.0 if rf_zero else 2.0 * f_imt_o / s_f
        if n_axes == 0:
            rf = 1.0
        no_good = not (good[0] or good[1] or good[2])
        cv = (sums[3, 0] + sums[3, 1] + sums[3, 2]) / (3.0 * denom)
        s_v = cv + v_imt_o
        zv = s_v == 0
        hv = 0.0 if zv else (cv - v_imt_o) / s_v
        cp = (sums[4, 0] + sums[4, 1] + sums[4, 2]) / (3.0 * denom)
        s_p = cp + p_imt_o
        zp = s_p == 0
        hp = 0.0 if zp else (cp - p_imt_o) / s_p
        rv = 1.0 - 0.5 * hv - 0.5 * hp if have else 1.0
        deg = no_good or rf_zero or (not have) or zv or zp
        for d in range(3):
            out[0, d] = rf
            out[1, d] = rv
            out[4, d] = 1.0 if deg else 0.0
    else:
        for d in range(3):
            s_f = f_cnt[d] + imt[0, d]
            rf_zero = s_f == 0
            rf = 1.0 if rf_zero else 2.0 * imt[0, d] / s_f
            if not moved[d]:
                rf = 1.0
            cv = sums[3, d] / denom
            s_v = cv + imt[1, d]
            zv = s_v == 0
            hv = 0.0 if zv else (cv - imt[1, d]) / s_v
            cp = sums[4, d] / denom
            s_p = cp + imt[2, d]
            zp = s_p == 0
            hp = 0.0 if zp else (cp - imt[2, d]) / s_p
            out[0, d] = rf
            out[1, d] = 1.0 - 0.5 * hv - 0.5 * hp if have else 1.0
            deg = (not good[d]) or rf_zero or (not have) or zv or zp
            out[4, d] = 1.0 if deg else 0.0
    total = 0.0
    for d in range(3):
        out[2, d] = 0.0 if v[d] * f[d] > 0 else r_a
        out[3, d] = out[0, d] + out[1, d] - out[2, d]
        total += out[3, d]
    return total / 3.0


def _span_sums(x: np.ndarray, w: int | None) -> np.ndarray:
    """Sums of ``x`` (T, 3) over the last ``w`` rows up to each row (all rows so far when ``w`` is None).

    Cumulative sums for the trial so far; sliding-window views for a window, so that a window
    holding only exact zeros sums to exactly zero.
    """
    if w is None:
        return np.cumsum(x, axis=0)
    padded = np.concatenate([np.zeros((w - 1, x.shape[1])), x])
    return sliding_window_view(padded, w, axis=0).sum(axis=-1)


def expert_reward_terms_trace(
    force: np.ndarray,
    velocity: np.ndarray,
    criteria: SkillCriteria,
    reading: RewardReading | None = None,
    *,
    window_cycles: int | None | str = "reading",
    r_a: float | None = None,
    pooled_axes: bool | None = None,
    dt_s: float = CONTROL_CYCLE_S,
) -> dict[str, np.ndarray]:
    """Every term of :class:`ExpertReward` for a whole trial, vectorised.

    Parameters
    ----------
    force : ndarray, shape (T, 3), N
    velocity : ndarray, shape (T, 3), m/s
    criteria, reading, window_cycles, r_a, pooled_axes, dt_s
        As for :class:`ExpertReward`.

    Returns
    -------
    dict of ndarray, each shape (T, 3)
        ``comfort``, ``smoothness``, ``penalty``, ``total_axes`` and ``degenerate``; row t equals
        ``ExpertReward.step`` at cycle t after a reset (tested to 1e-9).
    """
    rd = _resolve(reading, window_cycles, r_a, pooled_axes)
    _check_args(criteria, dt_s)
    f = np.asarray(force, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 3 or f.shape != v.shape:
        raise ValueError(f"force and velocity must both have shape (T, 3), got {f.shape} and {v.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
        raise ValueError("force and velocity must be finite")
    t_len = f.shape[0]
    if t_len == 0:
        empty = np.zeros((0, 3))
        return {"comfort": empty, "smoothness": empty, "penalty": empty, "total_axes": empty,
                "degenerate": np.zeros((0, 3), dtype=bool)}
    w = rd.window_cycles
    energy_t, effective_t, move_t = _contributions(f, v, dt_s)
    energy = _span_sums(energy_t, w)
    effective = _span_sums(effective_t, w)
    n_move = np.rint(_span_sums(move_t, w))
    dv = np.zeros((t_len, 3))
    dp = np.zeros((t_len, 3))
    dv[1:] = np.abs(np.diff(v, axis=0))
    dp[1:] = np.abs(np.diff(f, axis=0))
    if w is None:
        dv_sum, dp_sum = _span_sums(dv, None), _span_sums(dp, None)
    else:  # a window of w cycles holds w - 1 changes (w = 2: just the latest one)
        dv_sum, dp_sum = (dv, dp) if w == 2 else (_span_sums(dv, w - 1), _span_sums(dp, w - 1))
    n_diff = np.arange(t_len) if w is None else np.minimum(np.arange(t_len), w - 1)
    rf, rv, pen, deg = _terms(energy, effective, n_move, dv_sum, dp_sum, n_diff, v * f > 0, criteria, rd)
    rf, rv, deg = np.array(rf), np.array(rv), np.array(deg)
    return {"comfort": rf, "smoothness": rv, "penalty": pen, "total_axes": rf + rv - pen, "degenerate": deg}


def expert_reward_trace(
    force: np.ndarray,
    velocity: np.ndarray,
    criteria: SkillCriteria,
    reading: RewardReading | None = None,
    **kwargs: Any,
) -> np.ndarray:
    """Per-axis expert reward (Eq. 18) of a whole trial, shape (T, 3); equals stepping.

    The scalar reward of cycle t is ``expert_reward_trace(...)[t].mean()``. Keyword arguments
    as for :func:`expert_reward_terms_trace`.
    """
    return expert_reward_terms_trace(force, velocity, criteria, reading, **kwargs)["total_axes"]

"""Fuzzy sub-motion inference (paper section 3.3.2, Table 1, Eq. 22-23).

Each per-axis state ``(F_d[t], dF_d[t])`` is assigned one of the four sub-motions of a
collaborative transfer — acceleration (Accel), rapid transfer (RT), deceleration (Decel) and
fine adjustment (FA) — by a fuzzy rule table over six levels of the force and six levels of
the force change.

Reading of Eq. 22 (the printed cases are inconsistent: the PH case says ``b <= F`` while its
formula ramps from ``a``; the PS/PM conditions overlap). We implement the standard triangular
partition drawn in Figure 7, with ``a = max/2`` and ``b = max``, for ``x >= 0``::

    PS(x) = clip(1 - x/a, 0, 1)                  peak 1 at x = 0, zero from x = a
    PM(x) = max(min(x/a, (b - x)/(b - a)), 0)    peak 1 at x = a, zero at 0 and from x = b
    PH(x) = clip((x - a)/(b - a), 0, 1)          zero up to a, 1 from x = b on (shoulder)

and 0 for ``x < 0``; the negative levels mirror them: ``NS(x) = PS(-x)``, ``NM(x) = PM(-x)``,
``NH(x) = PH(-x)``. For every x the memberships of one side sum to 1 (a partition of unity),
and both PS and NS equal 1 at x = 0 exactly.

Eq. 23: ``z_p = sum over Table-1 cells (A, B) that name sub-motion p of
lambda_A(F) * lambda_B(dF)``; the sub-motion is ``argmax_p z_p``. Ties (which occur only on
measure-zero sets such as F = 0 exactly) go to the first sub-motion in the order
Accel, RT, Decel, FA.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from myocollab.jit import kernel


class SubMotion(IntEnum):
    """The four sub-motions of a collaborative transfer (Figure 6), in the paper's order."""

    ACCEL = 0
    RT = 1
    DECEL = 2
    FA = 3


#: Short names of the sub-motions, indexed by :class:`SubMotion`.
SUB_MOTION_NAMES: tuple[str, ...] = ("Accel", "RT", "Decel", "FA")
#: The six fuzzy levels in the column/row order of Table 1.
LEVELS: tuple[str, ...] = ("PH", "PM", "PS", "NS", "NM", "NH")

_A, _R, _D, _F = SubMotion.ACCEL, SubMotion.RT, SubMotion.DECEL, SubMotion.FA

#: Table 1 of the paper, written once. Rows: arm-force-change level, columns: arm-force level,
#: both in the order of :data:`LEVELS` (PH, PM, PS, NS, NM, NH).
RULE_TABLE: np.ndarray = np.array(
    [
        # force:  PH  PM  PS  NS  NM  NH        force change
        [_A, _A, _A, _D, _D, _D],  # PH
        [_R, _A, _A, _D, _D, _R],  # PM
        [_R, _R, _F, _F, _R, _R],  # PS
        [_R, _R, _F, _F, _R, _R],  # NS
        [_R, _D, _D, _A, _A, _R],  # NM
        [_D, _D, _D, _A, _A, _A],  # NH
    ],
    dtype=np.int64,
)
RULE_TABLE.setflags(write=False)
#: One-hot of Table 1: (36 cells, 4 sub-motions), row-major over (force-change level, force level).
_CELL_TO_MOTION: np.ndarray = np.eye(len(SubMotion))[RULE_TABLE.reshape(-1)]


def memberships(x: np.ndarray, max_value: float) -> np.ndarray:
    """Triangular memberships of Eq. 22 (our reading, see the module docstring).

    Parameters
    ----------
    x : array_like, shape (N,)
        Force (N) or force change (N per control cycle).
    max_value : float
        The preset maximum ``b`` (> 0); ``a = b / 2``.

    Returns
    -------
    ndarray, shape (N, 6)
        Membership of each sample in PH, PM, PS, NS, NM, NH (order of :data:`LEVELS`).
        Non-finite inputs give all-zero rows.
    """
    if not (np.isfinite(max_value) and max_value > 0):
        raise ValueError(f"max_value must be a finite number > 0, got {max_value}")
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    b = float(max_value)
    a = 0.5 * b
    n = x.shape[0]
    finite = np.isfinite(x)
    # Both sides at once: v[0] = x (positive levels), v[1] = -x (negative levels); a side is "on"
    # where its v >= 0 (both at x = 0, where PS = NS = 1).
    v = np.empty((2, n))
    v[0] = np.where(finite, x, 0.0)
    np.negative(v[0], out=v[1])
    on = v >= 0.0
    out6 = np.empty((6, n))
    # rows of out6: PH, PM, PS, NS, NM, NH (order of LEVELS)
    high = np.minimum(np.maximum((v - a) / (b - a), 0.0), 1.0) * on
    medium = np.maximum(np.minimum(v / a, (b - v) / (b - a)), 0.0) * on
    small = np.minimum(np.maximum(1.0 - v / a, 0.0), 1.0) * on
    out6[0], out6[1], out6[2] = high[0], medium[0], small[0]
    out6[3], out6[4], out6[5] = small[1], medium[1], high[1]
    out = out6.T.copy()
    out[~finite] = 0.0
    return out


def sub_motion_scores(
    force_n: np.ndarray, dforce_n: np.ndarray, force_max_n: float, dforce_max_n: float
) -> np.ndarray:
    """Membership value ``z_p`` of each sub-motion (first line of Eq. 23).

    Parameters
    ----------
    force_n : array_like, shape (N,), N
        Per-axis force F_d[t].
    dforce_n : array_like, shape (N,), N
        Per-axis force change dF_d[t] (per control cycle).
    force_max_n, dforce_max_n : float
        Preset maxima ``b`` of the force and of the force change.

    Returns
    -------
    ndarray, shape (N, 4)
        ``z`` for Accel, RT, Decel, FA.
    """
    f = np.asarray(force_n, dtype=np.float64).reshape(-1)
    df = np.asarray(dforce_n, dtype=np.float64).reshape(-1)
    if f.shape != df.shape:
        raise ValueError(f"force_n and dforce_n must have the same length, got {f.shape} and {df.shape}")
    lam_a = memberships(f, force_max_n)  # (N, 6) over force levels (columns)
    lam_b = memberships(df, dforce_max_n)  # (N, 6) over force-change levels (rows)
    cell = lam_b[:, :, None] * lam_a[:, None, :]  # (N, 6 rows, 6 cols)
    return cell.reshape(f.shape[0], -1) @ _CELL_TO_MOTION  # sum of the cells naming each p


def classify_sub_motion(
    force_n: np.ndarray, dforce_n: np.ndarray, force_max_n: float, dforce_max_n: float
) -> np.ndarray:
    """Sub-motion by the maximum-membership rule (second line of Eq. 23).

    Parameters are as for :func:`sub_motion_scores`.

    Returns
    -------
    ndarray of int, shape (N,)
        :class:`SubMotion` values. Samples with a non-finite force or change (all-zero
        scores) go to FA.

    Notes
    -----
    Computed by a compiled kernel (:mod:`myocollab.jit`) that evaluates the same memberships
    and cell products as :func:`sub_motion_scores` and takes the first maximum; it gives the
    same classes as ``argmax(sub_motion_scores(...))`` (tested on random and edge inputs incl.
    0, -0, nan, inf, level points and boundaries) at ~1/100 of the cost for a 3-vector.
    """
    for name, value in (("force_max_n", force_max_n), ("dforce_max_n", dforce_max_n)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value}")
    f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(-1)
    df = np.ascontiguousarray(dforce_n, dtype=np.float64).reshape(-1)
    if f.shape != df.shape:
        raise ValueError(f"force_n and dforce_n must have the same length, got {f.shape} and {df.shape}")
    out = np.empty(f.shape[0], dtype=np.int64)
    _classify_kernel(f, df, float(force_max_n), float(dforce_max_n), _RULES_FLAT, out)
    return out


#: Table 1 flattened row-major (force-change level, force level), for the compiled classifier.
_RULES_FLAT: np.ndarray = np.ascontiguousarray(RULE_TABLE.reshape(-1))


@kernel
def _classify_kernel(
    f: np.ndarray, df: np.ndarray, fmax: float, dfmax: float, rules: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled by numba (tested against sub_motion_scores + argmax)
    """Compiled :func:`classify_sub_motion`: per sample, the memberships of Eq. 22 computed as in
    :func:`memberships` (same operations, same order), the 36 cell products of Eq. 23 summed in
    row-major order into ``z``, then the first maximum (FA when every ``z`` is 0)."""
    lam = np.empty((2, 6))
    z = np.empty(4)
    for i in range(f.shape[0]):
        for j in range(2):
            x = f[i] if j == 0 else df[i]
            b = fmax if j == 0 else dfmax
            a = 0.5 * b
            if not np.isfinite(x):
                for k in range(6):
                    lam[j, k] = 0.0
                continue
            for side in range(2):
                v = x if side == 0 else -x
                on = 1.0 if v >= 0.0 else 0.0
                t = (v - a) / (b - a)
                t = t if t >= 0.0 else 0.0
                high = (t if t <= 1.0 else 1.0) * on
                m1 = v / a
                m2 = (b - v) / (b - a)
                t = m1 if m1 <= m2 else m2
                medium = (t if t >= 0.0 else 0.0) * on
                t = 1.0 - v / a
                t = t if t >= 0.0 else 0.0
                small = (t if t <= 1.0 else 1.0) * on
                if side == 0:  # PH, PM, PS
                    lam[j, 0], lam[j, 1], lam[j, 2] = high, medium, small
                else:  # NS, NM, NH
                    lam[j, 3], lam[j, 4], lam[j, 5] = small, medium, high
        for p in range(4):
            z[p] = 0.0
        for r in range(6):  # force-change level (row of Table 1)
            for c in range(6):  # force level (column)
                z[rules[r * 6 + c]] += lam[1, r] * lam[0, c]
        best = 0
        total = 0.0
        for p in range(4):
            total += z[p]
            if z[p] > z[best]:
                best = p
        out[i] = best if total > 0.0 else 3  # SubMotion.FA


def level_point(level: str, max_value: float) -> float:
    """A representative value of a level: membership 1 there (within 1e-9) and ~0 elsewhere.

    PH -> b, PM -> a, PS -> +1e-9 b (just right of zero, so that NS is 0), and mirrored.
    """
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    mag = {"H": 1.0, "M": 0.5, "S": 1e-9}[level[1]] * max_value
    return mag if level[0] == "P" else -mag


@dataclass(frozen=True)
class FuzzySubMotionClassifier:
    """Per-axis sub-motion inference with fixed preset maxima.

    Attributes
    ----------
    force_max_n : float
        Preset maximum interaction force ``b`` of Eq. 22, N (``a`` is half of it).
    dforce_max_n : float
        Preset maximum force change per control cycle, N.
    """

    force_max_n: float
    dforce_max_n: float

    def __post_init__(self) -> None:
        for name in ("force_max_n", "dforce_max_n"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FuzzySubMotionClassifier.{name} must be a finite number > 0, got {value}")

    @classmethod
    def from_forces(
        cls, force_n: np.ndarray, dforce_n: np.ndarray, quantile: float = 0.95
    ) -> FuzzySubMotionClassifier:
        """Set the preset maxima from recorded forces (e.g. the demonstrations).

        Parameters
        ----------
        force_n, dforce_n : array_like, any shape, N
            Forces and per-cycle force changes; all axes pooled.
        quantile : float
            The maximum is this quantile of the absolute values (robust to spikes).
        """
        if not 0.0 < quantile <= 1.0:
            raise ValueError(f"quantile must be in (0, 1], got {quantile}")
        f = np.abs(np.asarray(force_n, dtype=np.float64)).reshape(-1)
        df = np.abs(np.asarray(dforce_n, dtype=np.float64)).reshape(-1)
        f, df = f[np.isfinite(f)], df[np.isfinite(df)]
        if f.size == 0 or df.size == 0:
            raise ValueError("from_forces needs at least one finite force and force change")
        fmax, dfmax = float(np.quantile(f, quantile)), float(np.quantile(df, quantile))
        if fmax <= 0 or dfmax <= 0:
            raise ValueError(
                f"the {quantile:g} quantile of |force| ({fmax:g}) or |force change| ({dfmax:g}) is zero; "
                "the recording holds no interaction"
            )
        return cls(fmax, dfmax)

    def scores(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """``z`` per sub-motion, shape (N, 4) (see :func:`sub_motion_scores`)."""
        return sub_motion_scores(force_n, dforce_n, self.force_max_n, self.dforce_max_n)

    def classify(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Sub-motion per sample, shape (N,) int (see :func:`classify_sub_motion`)."""
        return classify_sub_motion(force_n, dforce_n, self.force_max_n, self.dforce_max_n)

    def classify_into(self, force_n: np.ndarray, dforce_n: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`classify` for the real-time loop: no validation, no allocation.

        Parameters
        ----------
        force_n, dforce_n : ndarray, shape (N,), float64, C-contiguous, N
        out : ndarray, shape (N,), int64
            Receives the sub-motions; returned.
        """
        _CLASSIFY(force_n, dforce_n, self.force_max_n, self.dforce_max_n, _RULES_FLAT, out)
        return out

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the classifier kernel now, not in the first cycle."""
        global _CLASSIFY
        _CLASSIFY = _classify_kernel.compiled()
        self.classify_into(np.zeros(3), np.zeros(3), np.empty(3, dtype=np.int64))


_CLASSIFY = _classify_kernel

"""Skill criteria from human demonstrations (paper Sec. 3.1, Eq. 11-16).

Quantities, per axis d of the robot base frame and per control cycle t:

* Eq. 11, demonstration equivalent force ``F_imt = mean_d( sum_t |F_d dx_d| / sum_t |dx_d| )``
* Eq. 12, collaboration equivalent force
  ``F_cnt = mean_d( sum_t |F_d dx_d| / sum_t sign(F_d dx_d) |dx_d| )`` (motion against the
  force counts negatively in the effective distance; samples with F = 0 count as zero)
* Eq. 13, comfort ``R_F = 1 - (F_cnt - F_imt) / (F_cnt + F_imt)``
* Eq. 14/15, smoothness ``V = sum_d sum_t |V_d[t] - V_d[t-1]| / 3N`` and the same ``P`` for F
* Eq. 16, ``R_V = 1 - (V_cnt - V_imt)/(2 (V_cnt + V_imt)) - (P_cnt - P_imt)/(2 (P_cnt + P_imt))``

``dx`` is the follower (robot) displacement in the cycle, ``V * dt``; in Eq. 11/12 ``dt``
cancels, in Eq. 14-16 it does not (``V`` is differenced per cycle), so criteria must be
computed at the same cycle as the behaviour they are compared with (:attr:`SkillCriteria.dt_s`).

Zero denominators (each returns a finite or documented value and a status, never NaN):

==========================  ==========================================  =====================
case                        value                                       status
==========================  ==========================================  =====================
Eq. 11/12, axis never moved F = 0, axis left out of the overall mean    ``"no_motion"``
Eq. 12, sum sign*|dx| <= 0  F_cnt = +inf (the limit; R_F -> 0)          ``"no_effective_motion"``
  (all/net reverse motion, or motion only while F = 0)
Eq. 13, F_cnt + F_imt = 0   R_F = 1 (both zero: identical)              ``degenerate`` True
Eq. 14/15, fewer than 2     V = P = 0                                   ``"too_few_samples"``
  samples
Eq. 16, V_cnt + V_imt = 0   that half-term is 0 (both zero: identical)  ``degenerate`` True
  (or P_cnt + P_imt = 0)
==========================  ==========================================  =====================

When every axis is ``"no_motion"`` the overall equivalent force is 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from myocollab.rig import Rig, RigMismatch, RigNotice, stored_rig

if TYPE_CHECKING:  # only for annotations; any object with t, force, velocity, meta works
    from myocollab.data.demos import Demonstration

__all__ = [
    "CRITERIA_RIG_FIELDS",
    "load_criteria",
    "save_criteria",
    "NO_EFFECTIVE_MOTION",
    "NO_MOTION",
    "OK",
    "TOO_FEW_SAMPLES",
    "AxisValue",
    "Score",
    "SkillCriteria",
    "comfort",
    "equivalent_force_cnt",
    "equivalent_force_imt",
    "extract_skill",
    "TrialScores",
    "resample_to_cycle",
    "score_trial",
    "smoothness",
    "smoothness_reward",
]

OK = "ok"
NO_MOTION = "no_motion"
NO_EFFECTIVE_MOTION = "no_effective_motion"
TOO_FEW_SAMPLES = "too_few_samples"

_FORMAT = "myocollab.SkillCriteria/1"
#: The rig fields criteria must share with the run that rewards or scores with them: the cycle
#: (Eq. 14-16 difference per cycle) and the velocity limit the demonstrations' follower obeyed.
CRITERIA_RIG_FIELDS: tuple[str, ...] = ("timing.control_cycle_s", "limits.v_max_m_s")


class AxisValue(NamedTuple):
    """A criterion per axis and overall.

    Attributes
    ----------
    per_axis : ndarray, shape (3,)
        Value per axis (units of the criterion).
    overall : float
        Mean over the axes that count (see the module table).
    status : tuple of str
        Per axis: ``"ok"`` or the zero-denominator case that applied.
    """

    per_axis: np.ndarray
    overall: float
    status: tuple[str, ...]

    @property
    def degenerate(self) -> np.ndarray:
        """Bool (3,): True where a zero-denominator rule applied."""
        return np.array([s != OK for s in self.status])


class Score(NamedTuple):
    """A reward term (Eq. 13 or 16) with its zero-denominator flag.

    Attributes
    ----------
    value : float or ndarray
        The term (same shape as the broadcast inputs).
    degenerate : bool or ndarray of bool
        True where a denominator was zero and the documented value was used.
    """

    value: Any
    degenerate: Any


# ----------------------------------------------------------------------------- helpers
def _check_pair(a: np.ndarray, b: np.ndarray, names: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    for arr, name in ((x, names[0]), (y, names[1])):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            row = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ValueError(f"{name} holds a non-finite value (first at row {row})")
    if x.shape != y.shape:
        raise ValueError(f"{names[0]} {x.shape} and {names[1]} {y.shape} must have the same shape")
    return x, y


def _force_sums(force: np.ndarray, dx: np.ndarray, axis: int = 0) -> tuple[np.ndarray, ...]:
    """Sums of Eq. 11/12 along ``axis``: (energy, distance, effective distance, moving count)."""
    work = force * dx
    adx = np.abs(dx)
    energy = np.add.reduce(np.abs(work), axis=axis)
    distance = np.add.reduce(adx, axis=axis)
    effective = np.add.reduce(np.sign(work) * adx, axis=axis)
    n_move = np.add.reduce(dx != 0, axis=axis)
    return energy, distance, effective, n_move


def _imt_from_sums(energy: np.ndarray, distance: np.ndarray, n_move: np.ndarray) -> np.ndarray:
    moved = n_move > 0
    return np.divide(energy, distance, out=np.zeros_like(energy, dtype=np.float64), where=moved & (distance > 0))


def _cnt_from_sums(energy: np.ndarray, effective: np.ndarray, n_move: np.ndarray) -> np.ndarray:
    """Eq. 12 from its sums: ratio where defined, +inf where moved without effective motion, else 0."""
    moved = n_move > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = energy / effective
    return np.where(moved & (effective > 0), ratio, np.where(moved, np.inf, 0.0))


def _comfort_value(f_cnt: np.ndarray, f_imt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 13 as ``2 F_imt / (F_cnt + F_imt)`` (algebraically equal; 0 for F_cnt = inf); 1 where both are 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s = f_cnt + f_imt
        val = 2.0 * f_imt / s
    zero = s == 0
    return np.where(zero, 1.0, val), zero


def _rel_diff(cnt: np.ndarray, imt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(cnt - imt) / (cnt + imt)``; 0 where both are 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s = cnt + imt
        val = (cnt - imt) / s
    zero = s == 0
    return np.where(zero, 0.0, val), zero


def _overall(per_axis: np.ndarray, counts: np.ndarray) -> float:
    if not np.any(counts):
        return 0.0
    return float(np.mean(per_axis[counts]))


# ----------------------------------------------------------------------------- Eq. 11-12
def equivalent_force_imt(force: np.ndarray, dx: np.ndarray) -> AxisValue:
    """Demonstration equivalent output force, Eq. 11.

    Parameters
    ----------
    force : ndarray, shape (N, 3), N
        Leader (operator) force per cycle.
    dx : ndarray, shape (N, 3), m
        Follower displacement per cycle (``velocity * dt``).

    Returns
    -------
    AxisValue
        ``per_axis[d] = sum |F_d dx_d| / sum |dx_d|`` (N); ``overall`` = mean over the axes that
        moved (all three in the usual case, which is Eq. 11 exactly). An axis that never moved
        gets 0 and status ``"no_motion"``.
    """
    f, d = _check_pair(force, dx, ("force", "dx"))
    energy, distance, _, n_move = _force_sums(f, d)
    per = _imt_from_sums(energy, distance, n_move)
    status = tuple(OK if n > 0 else NO_MOTION for n in n_move)
    return AxisValue(per, _overall(per, n_move > 0), status)


def equivalent_force_cnt(force: np.ndarray, dx: np.ndarray) -> AxisValue:
    """Collaboration equivalent output force, Eq. 12.

    Parameters
    ----------
    force : ndarray, shape (T, 3), N
        Operator force per cycle.
    dx : ndarray, shape (T, 3), m
        Robot displacement per cycle (``velocity * dt``).

    Returns
    -------
    AxisValue
        ``per_axis[d] = sum |F_d dx_d| / sum sign(F_d dx_d) |dx_d|`` (N). Reverse motion
        (against the force) reduces the effective distance. An axis without motion gets 0 and
        ``"no_motion"`` (left out of ``overall``); an axis whose effective distance is <= 0
        (all or net reverse motion, or motion only while the force is exactly 0) gets ``+inf``
        and ``"no_effective_motion"`` (so :func:`comfort` gives 0 there, and ``overall`` is inf).
    """
    f, d = _check_pair(force, dx, ("force", "dx"))
    energy, _, effective, n_move = _force_sums(f, d)
    per = _cnt_from_sums(energy, effective, n_move)
    status = tuple(NO_MOTION if n == 0 else (OK if e > 0 else NO_EFFECTIVE_MOTION) for n, e in zip(n_move, effective, strict=True))
    return AxisValue(per, _overall(per, n_move > 0), status)


# ----------------------------------------------------------------------------- Eq. 13
def comfort(f_cnt: float | np.ndarray, f_imt: float | np.ndarray) -> Score:
    """Collaborative comfort, Eq. 13: ``R_F = 1 - (F_cnt - F_imt) / (F_cnt + F_imt)``.

    Parameters
    ----------
    f_cnt : float or ndarray, N
        Equivalent force of the behaviour (>= 0; ``inf`` allowed, see Eq. 12).
    f_imt : float or ndarray, N
        Equivalent force of the demonstrations (finite, >= 0).

    Returns
    -------
    Score
        ``value`` in [0, 2]: 1 when equal to the demonstrations, > 1 when the operator needs
        less force, 0 for ``F_cnt = inf``. Where ``F_cnt + F_imt = 0`` the value is 1 and
        ``degenerate`` is True.
    """
    c = np.asarray(f_cnt, dtype=np.float64)
    i = np.asarray(f_imt, dtype=np.float64)
    if np.any(np.isnan(c)) or np.any(c < 0):
        raise ValueError(f"f_cnt must be >= 0 (inf allowed), got {f_cnt}")
    if not np.all(np.isfinite(i)) or np.any(i < 0):
        raise ValueError(f"f_imt must be finite and >= 0, got {f_imt}")
    val, zero = _comfort_value(c, i)
    if val.ndim == 0:
        return Score(float(val), bool(zero))
    return Score(val, zero)


# ----------------------------------------------------------------------------- Eq. 14-16
def smoothness(velocity: np.ndarray, force: np.ndarray) -> tuple[AxisValue, AxisValue]:
    """Motion and force smoothness, Eq. 14 (demonstrations) / Eq. 15 (collaboration).

    Parameters
    ----------
    velocity : ndarray, shape (N, 3), m/s
        Robot velocity per cycle.
    force : ndarray, shape (N, 3), N
        Operator force per cycle.

    Returns
    -------
    (V, P) : tuple of AxisValue
        ``V.per_axis[d]`` = mean over the N - 1 cycle-to-cycle changes of ``|V_d[t] - V_d[t-1]|``
        (m/s), ``V.overall`` = mean over the three axes (Eq. 14/15); the same for the force, P
        (N). With fewer than 2 samples both are 0 with status ``"too_few_samples"``.
    """
    v, f = _check_pair(velocity, force, ("velocity", "force"))
    if v.shape[0] < 2:
        st = (TOO_FEW_SAMPLES,) * 3
        return AxisValue(np.zeros(3), 0.0, st), AxisValue(np.zeros(3), 0.0, st)
    dv = np.abs(np.diff(v, axis=0)).mean(axis=0)
    dp = np.abs(np.diff(f, axis=0)).mean(axis=0)
    st = (OK,) * 3
    return AxisValue(dv, float(dv.mean()), st), AxisValue(dp, float(dp.mean()), st)


def smoothness_reward(
    v_cnt: float | np.ndarray, v_imt: float | np.ndarray, p_cnt: float | np.ndarray, p_imt: float | np.ndarray
) -> Score:
    """Collaborative smoothness, Eq. 16.

    ``R_V = 1 - (V_cnt - V_imt) / (2 (V_cnt + V_imt)) - (P_cnt - P_imt) / (2 (P_cnt + P_imt))``.

    Parameters
    ----------
    v_cnt, v_imt : float or ndarray, m/s
        Velocity smoothness of the behaviour and of the demonstrations (>= 0, finite).
    p_cnt, p_imt : float or ndarray, N
        Force smoothness of the behaviour and of the demonstrations (>= 0, finite).

    Returns
    -------
    Score
        ``value`` in [0, 2] (1 when equal to the demonstrations). A half-term whose
        denominator is 0 (both zero: identical) is 0 and sets ``degenerate``.
    """
    arrs = [np.asarray(a, dtype=np.float64) for a in (v_cnt, v_imt, p_cnt, p_imt)]
    for a, name in zip(arrs, ("v_cnt", "v_imt", "p_cnt", "p_imt"), strict=True):
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"{name} must be finite and >= 0, got {a}")
    rv, zv = _rel_diff(arrs[0], arrs[1])
    rp, zp = _rel_diff(arrs[2], arrs[3])
    val = 1.0 - 0.5 * rv - 0.5 * rp
    deg = zv | zp
    if np.ndim(val) == 0:
        return Score(float(val), bool(deg))
    return Score(val, deg)


# ----------------------------------------------------------------------------- criteria
@dataclass(frozen=True, eq=False)
class SkillCriteria:
    """The skill criteria of a set of demonstrations (Eq. 11 and 14), at one control cycle.

    Attributes
    ----------
    f_imt_n : ndarray, shape (3,), N
        Equivalent output force per axis (Eq. 11 inner ratio).
    v_imt_m_s : ndarray, shape (3,), m/s
        Mean absolute cycle-to-cycle velocity change per axis (Eq. 14).
    p_imt_n : ndarray, shape (3,), N
        Mean absolute cycle-to-cycle force change per axis (Eq. 14).
    f_imt_overall_n, v_imt_overall_m_s, p_imt_overall_n : float
        Means over the axes (Eq. 11 and 14 as printed; F over the axes that moved).
    n_demos : int
        Number of demonstrations pooled.
    n_cycles : int
        Control cycles pooled (after resampling to ``dt_s``).
    dt_s : float
        Control cycle the criteria were computed at, s.
    f_status : tuple of str
        Per-axis status of Eq. 11 (``"ok"`` or ``"no_motion"``).
    rig : Rig or None
        The rig the demonstrations were made on (stored in the JSON; None for criteria written
        before rigs were stored). Its control cycle is ``dt_s``.
    """

    f_imt_n: np.ndarray
    v_imt_m_s: np.ndarray
    p_imt_n: np.ndarray
    f_imt_overall_n: float
    v_imt_overall_m_s: float
    p_imt_overall_n: float
    n_demos: int
    n_cycles: int
    dt_s: float
    f_status: tuple[str, ...] = field(default=(OK, OK, OK))
    rig: Rig | None = None

    def __post_init__(self) -> None:
        for name in ("f_imt_n", "v_imt_m_s", "p_imt_n"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if arr.shape != (3,):
                raise ValueError(f"SkillCriteria.{name} must have 3 values, got {arr.shape[0]}")
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"SkillCriteria.{name} must be finite and >= 0, got {arr.tolist()}")
            object.__setattr__(self, name, arr)
        for name in ("f_imt_overall_n", "v_imt_overall_m_s", "p_imt_overall_n"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SkillCriteria.{name} must be finite and >= 0, got {v}")
            object.__setattr__(self, name, v)
        if not self.dt_s > 0:
            raise ValueError(f"SkillCriteria.dt_s must be > 0, got {self.dt_s}")
        if int(self.n_demos) < 1:
            raise ValueError(f"SkillCriteria.n_demos must be >= 1, got {self.n_demos}")
        st = tuple(str(s) for s in self.f_status)
        if len(st) != 3 or any(s not in (OK, NO_MOTION) for s in st):
            raise ValueError(f"SkillCriteria.f_status must be 3 of 'ok'/'no_motion', got {st}")
        object.__setattr__(self, "f_status", st)
        if self.rig is not None and not np.isclose(self.rig.timing.control_cycle_s, self.dt_s, rtol=1e-9, atol=0):
            raise RigMismatch(
                f"SkillCriteria: dt_s {self.dt_s:g} s but the rig's control cycle is {self.rig.timing.control_cycle_s:g} s"
            )

    def check_rig(self, rig: Rig, what: str = "skill criteria") -> None:
        """Refuse criteria made for another cycle or velocity limit than ``rig``'s (both values named).

        Criteria without a stored rig are compared through their ``dt_s`` (the cycle) only.
        """
        if self.rig is None:
            if not np.isclose(self.dt_s, rig.timing.control_cycle_s, rtol=1e-9, atol=0):
                raise RigMismatch(
                    f"{what} was made for another rig (timing.control_cycle_s: {what} {self.dt_s:g} vs this rig "
                    f"{rig.timing.control_cycle_s:g}); refusing to use it"
                )
            return
        rig.check(self.rig, what=what, parts=CRITERIA_RIG_FIELDS)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary (plain floats, lists and ints)."""
        return {
            "format": _FORMAT,
            "f_imt_n": [float(v) for v in self.f_imt_n],
            "v_imt_m_s": [float(v) for v in self.v_imt_m_s],
            "p_imt_n": [float(v) for v in self.p_imt_n],
            "f_imt_overall_n": self.f_imt_overall_n,
            "v_imt_overall_m_s": self.v_imt_overall_m_s,
            "p_imt_overall_n": self.p_imt_overall_n,
            "n_demos": int(self.n_demos),
            "n_cycles": int(self.n_cycles),
            "dt_s": float(self.dt_s),
            "f_status": list(self.f_status),
            "rig": None if self.rig is None else self.rig.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SkillCriteria:
        """Rebuild from :meth:`to_dict` output; missing or bad fields are named in the error."""
        if not isinstance(d, dict):
            raise ValueError(f"SkillCriteria.from_dict expects a dict, got {type(d).__name__}")
        if d.get("format") != _FORMAT:
            raise ValueError(f"SkillCriteria: field 'format' must be {_FORMAT!r}, got {d.get('format')!r}")
        keys = ("f_imt_n", "v_imt_m_s", "p_imt_n", "f_imt_overall_n", "v_imt_overall_m_s", "p_imt_overall_n",
                "n_demos", "n_cycles", "dt_s")
        missing = [k for k in keys if k not in d]
        if missing:
            raise ValueError(f"SkillCriteria: missing field(s) {', '.join(missing)}")
        return cls(
            f_imt_n=np.asarray(d["f_imt_n"], dtype=np.float64),
            v_imt_m_s=np.asarray(d["v_imt_m_s"], dtype=np.float64),
            p_imt_n=np.asarray(d["p_imt_n"], dtype=np.float64),
            f_imt_overall_n=d["f_imt_overall_n"],
            v_imt_overall_m_s=d["v_imt_overall_m_s"],
            p_imt_overall_n=d["p_imt_overall_n"],
            n_demos=int(d["n_demos"]),
            n_cycles=int(d["n_cycles"]),
            dt_s=float(d["dt_s"]),
            f_status=tuple(d.get("f_status", (OK, OK, OK))),
            rig=None if d.get("rig") is None else stored_rig(d["rig"], what="SkillCriteria"),
        )

    def equals(self, other: SkillCriteria, atol: float = 0.0) -> bool:
        """Same values (arrays within ``atol``), counts, cycle and status (the stored rig is not compared)."""
        a, b = self.to_dict(), other.to_dict()
        a.pop("rig")
        b.pop("rig")
        for k, v in a.items():
            if isinstance(v, list) and v and isinstance(v[0], float):
                if not np.allclose(v, b[k], atol=atol, rtol=0.0):
                    return False
            elif isinstance(v, float):
                if abs(v - b[k]) > atol:
                    return False
            elif v != b[k]:
                return False
        return True


def resample_to_cycle(t: np.ndarray, x: np.ndarray, dt_s: float) -> np.ndarray:
    """Mean of ``x`` over each control cycle of length ``dt_s``, starting at ``t[0]``.

    Each sample is held over its own sampling interval (zero-order hold), so for velocity the
    cycle mean is the displacement over the cycle divided by ``dt_s``. When ``dt_s`` is the
    sample interval the data are returned as they are; when it is a whole multiple k of it,
    the result is the mean of each block of k samples. An incomplete last cycle is dropped.

    Parameters
    ----------
    t : ndarray, shape (N,), s
        Uniform sample times.
    x : ndarray, shape (N, K)
        Samples.
    dt_s : float
        Cycle length, s; must not be shorter than the sample interval (no upsampling).

    Returns
    -------
    ndarray, shape (J, K)
        ``J = floor(N * h / dt_s)`` cycle means, ``h`` the sample interval.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if t.shape[0] < 2:
        raise ValueError("need at least 2 samples to know the sample interval")
    h = float(np.median(np.diff(t)))
    if not h > 0:
        raise ValueError("sample times must be increasing")
    if abs(h - dt_s) <= 1e-6 * dt_s:
        return x.copy()
    if dt_s < h:
        raise ValueError(
            f"samples every {h:g} s are coarser than the cycle dt_s={dt_s:g} s; refusing to upsample "
            "(compute the criteria at the data's own cycle or record faster)"
        )
    n = x.shape[0]
    k = dt_s / h
    if abs(k - round(k)) < 1e-6:
        k_int = int(round(k))
        j = n // k_int
        return x[: j * k_int].reshape(j, k_int, x.shape[1]).mean(axis=1)
    edges = np.arange(n + 1) * h  # zero-order-hold sample edges
    cum = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x * h, axis=0)], axis=0)
    j = int(np.floor(n * h / dt_s + 1e-9))
    bounds = np.arange(j + 1) * dt_s
    at = np.stack([np.interp(bounds, edges, cum[:, c]) for c in range(x.shape[1])], axis=1)
    return np.diff(at, axis=0) / dt_s


def extract_skill(demos: Sequence[Demonstration], dt_s: float | None = None, rig: Rig | None = None) -> SkillCriteria:
    """Skill criteria F_imt, V_imt, P_imt of a set of demonstrations at control cycle ``dt_s``.

    Each demonstration is first brought to the control cycle with :func:`resample_to_cycle`
    (the reward compares cycle-to-cycle changes, which depend on the cycle). The sums of
    Eq. 11 and 14 are then pooled over all demonstrations: numerators and denominators add
    up across demonstrations (as if they were one long demonstration), and cycle-to-cycle
    changes never straddle two demonstrations.

    Parameters
    ----------
    demos : sequence of Demonstration
        Each with ``t`` (N,) s, ``force`` (N, 3) N and ``velocity`` (N, 3) m/s.
    dt_s : float, optional
        Control cycle, s (paper: 0.05); default: the rig's (one given with a rig must equal it).
    rig : Rig, optional
        The rig the demonstrations were made on, stored in the criteria.

    Returns
    -------
    SkillCriteria
    """
    if rig is not None:
        if dt_s is not None and not np.isclose(dt_s, rig.timing.control_cycle_s, rtol=1e-9, atol=0):
            raise RigMismatch(f"extract_skill: dt_s {dt_s:g} s vs the rig's control cycle {rig.timing.control_cycle_s:g} s")
        dt_s = rig.timing.control_cycle_s
    if dt_s is None or not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if len(demos) == 0:
        raise ValueError("extract_skill needs at least one demonstration, got none")
    energy = np.zeros(3)
    distance = np.zeros(3)
    n_move = np.zeros(3, dtype=np.int64)
    dv_sum = np.zeros(3)
    dp_sum = np.zeros(3)
    n_diff = 0
    n_cycles = 0
    for i, demo in enumerate(demos):
        label = str(getattr(demo, "meta", {}).get("demo_id", "")) or f"#{i}"
        try:
            f = resample_to_cycle(demo.t, demo.force, dt_s)
            v = resample_to_cycle(demo.t, demo.velocity, dt_s)
            f, v = _check_pair(f, v, ("force", "velocity"))
        except ValueError as exc:
            raise ValueError(f"demonstration {label}: {exc}") from exc
        if f.shape[0] < 2:
            raise ValueError(
                f"demonstration {label}: only {f.shape[0]} control cycle(s) of {dt_s:g} s; need at least 2"
            )
        e, dist, _, nm = _force_sums(f, v * dt_s)
        energy += e
        distance += dist
        n_move += nm
        dv_sum += np.abs(np.diff(v, axis=0)).sum(axis=0)
        dp_sum += np.abs(np.diff(f, axis=0)).sum(axis=0)
        n_diff += f.shape[0] - 1
        n_cycles += f.shape[0]
    f_imt = _imt_from_sums(energy, distance, n_move)
    v_imt = dv_sum / n_diff
    p_imt = dp_sum / n_diff
    return SkillCriteria(
        f_imt_n=f_imt,
        v_imt_m_s=v_imt,
        p_imt_n=p_imt,
        f_imt_overall_n=_overall(f_imt, n_move > 0),
        v_imt_overall_m_s=float(v_imt.mean()),
        p_imt_overall_n=float(p_imt.mean()),
        n_demos=len(demos),
        n_cycles=n_cycles,
        dt_s=float(dt_s),
        f_status=tuple(OK if n > 0 else NO_MOTION for n in n_move),
        rig=rig,
    )


def save_criteria(criteria: SkillCriteria, path: Any, **extra: Any) -> None:
    """Write ``criteria`` (with its rig) and ``extra`` JSON fields (e.g. ``source``) to ``path`` atomically."""
    import json

    from myocollab.atomic import write_text_atomic

    write_text_atomic(path, json.dumps({**criteria.to_dict(), **extra}, indent=2) + "\n")


def load_criteria(path: Any, rig: Rig | None = None) -> SkillCriteria:
    """Read criteria written by :func:`save_criteria` (extra fields ignored); with ``rig``, check them.

    Criteria written before rigs were stored load with ``rig=None`` and a ``RigNotice``; their
    ``dt_s`` is still compared with the rig's cycle.

    Raises
    ------
    FileNotFoundError, ValueError
        A missing or invalid file (named); :class:`~myocollab.rig.RigMismatch` for criteria of
        another cycle or velocity limit (both values named).
    """
    import json
    from pathlib import Path

    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from exc
    if not isinstance(d, dict):
        raise ValueError(f"{p}: expected a JSON object")
    known = {"format", "f_imt_n", "v_imt_m_s", "p_imt_n", "f_imt_overall_n", "v_imt_overall_m_s", "p_imt_overall_n",
             "n_demos", "n_cycles", "dt_s", "f_status", "rig"}
    try:
        crit = SkillCriteria.from_dict({k: v for k, v in d.items() if k in known})
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from exc
    if crit.rig is None:
        import warnings

        warnings.warn(f"skill criteria {p} store no rig (written before rigs were stored); only their cycle "
                      f"dt_s={crit.dt_s:g} s is checked", RigNotice, stacklevel=2)
    if rig is not None:
        crit.check_rig(rig, what=f"skill criteria {p}")
    return crit


# ----------------------------------------------------------------------------- whole trials
@dataclass(frozen=True, eq=False)
class TrialScores:
    """Comfort and smoothness of one whole collaboration trial against the criteria (Table 4).

    Attributes
    ----------
    f_cnt, v_cnt, p_cnt : AxisValue
        Eq. 12 and Eq. 15 over the trial.
    comfort_axes : ndarray, shape (3,)
        Eq. 13 per axis (1 on an axis that did not move: no evidence).
    comfort : float
        Eq. 13 on the overall equivalent forces (as printed in the paper).
    smoothness_axes : ndarray, shape (3,)
        Eq. 16 per axis (1 for a trial of fewer than 2 cycles: no evidence).
    smoothness : float
        Eq. 16 on the overall V and P.
    aligned_fraction : float
        Fraction of (cycle, axis) pairs with ``V_d * F_d > 0`` (constraint C2 of Eq. 17).
    """

    f_cnt: AxisValue
    v_cnt: AxisValue
    p_cnt: AxisValue
    comfort_axes: np.ndarray
    comfort: float
    smoothness_axes: np.ndarray
    smoothness: float
    aligned_fraction: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe summary (``inf`` equivalent forces are written as the string "inf")."""

        def num(x: float) -> float | str:
            return float(x) if np.isfinite(x) else "inf"

        return {
            "f_cnt_n": [num(v) for v in self.f_cnt.per_axis],
            "f_cnt_overall_n": num(self.f_cnt.overall),
            "f_cnt_status": list(self.f_cnt.status),
            "v_cnt_m_s": [float(v) for v in self.v_cnt.per_axis],
            "p_cnt_n": [float(v) for v in self.p_cnt.per_axis],
            "comfort_axes": [float(v) for v in self.comfort_axes],
            "comfort": float(self.comfort),
            "smoothness_axes": [float(v) for v in self.smoothness_axes],
            "smoothness": float(self.smoothness),
            "aligned_fraction": float(self.aligned_fraction),
        }


def score_trial(force: np.ndarray, velocity: np.ndarray, criteria: SkillCriteria) -> TrialScores:
    """Eq. 12, 13, 15 and 16 over one whole trial sampled at ``criteria.dt_s``.

    Parameters
    ----------
    force : ndarray, shape (T, 3), N
        Operator force per control cycle.
    velocity : ndarray, shape (T, 3), m/s
        Robot velocity per control cycle.
    criteria : SkillCriteria
        The demonstrations' criteria (same cycle).

    Returns
    -------
    TrialScores
    """
    f, v = _check_pair(force, velocity, ("force", "velocity"))
    f_cnt = equivalent_force_cnt(f, v * criteria.dt_s)
    v_cnt, p_cnt = smoothness(v, f)
    moved = np.array([s != NO_MOTION for s in f_cnt.status])
    rf_axes = np.where(moved, comfort(f_cnt.per_axis, criteria.f_imt_n).value, 1.0)
    rf = comfort(f_cnt.overall, criteria.f_imt_overall_n).value
    rv_axes = smoothness_reward(v_cnt.per_axis, criteria.v_imt_m_s, p_cnt.per_axis, criteria.p_imt_n).value
    rv = smoothness_reward(v_cnt.overall, criteria.v_imt_overall_m_s, p_cnt.overall, criteria.p_imt_overall_n).value
    if v_cnt.status[0] == TOO_FEW_SAMPLES:  # no cycle-to-cycle change observed: no evidence, neutral
        rv_axes, rv = np.ones(3), 1.0
    aligned = float(np.mean(f * v > 0)) if f.size else 0.0
    return TrialScores(f_cnt, v_cnt, p_cnt, np.asarray(rf_axes), float(rf), np.asarray(rv_axes), float(rv), aligned)

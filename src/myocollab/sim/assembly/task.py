"""Task rules of the assembly trial (paper section 4.5 a-c) and the per-trial record.

- success: the peg is inserted more than ``success_depth_m`` (10 mm) within ``time_limit_s`` (30 s);
- safety: a peg-fixture contact force above ``f_stop_n`` (50 N) stops the trial at once; it fails;
- assembly time: from the start to the first cycle with insertion > 10 mm (s);
- assembly error (Eq. 29): ``e = sqrt(e_x^2 + e_y^2)``, the XY deviation of the peg from the hole
  axis at the end of the trial (mm).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.jit import kernel

__all__ = ["TrialRecord", "assembly_error_mm"]


@kernel
def error_xy_mm(ex: float, ey: float) -> float:
    """Eq. 29 of the XY deviation ``(ex, ey)`` (m) from the hole axis, mm (also compiled into the
    environment's step, ``env._record_kernel``)."""
    return 1e3 * math.sqrt(ex * ex + ey * ey)


def assembly_error_mm(position_m: np.ndarray, hole_m: np.ndarray | None = None) -> float:
    """Eq. 29: XY distance between the peg tip and the hole axis, mm.

    Parameters
    ----------
    position_m : ndarray, shape (3,) or (2,), m
        Final peg-tip position.
    hole_m : ndarray, shape (>=2,), m, optional
        Hole top centre (default: the origin).
    """
    p = np.asarray(position_m, dtype=np.float64)
    h = np.zeros(2) if hole_m is None else np.asarray(hole_m, dtype=np.float64)[:2]
    return float(error_xy_mm.py_func(float(p[0] - h[0]), float(p[1] - h[1])))


@dataclass
class TrialRecord:
    """Everything one assembly trial produced, one row per control cycle.

    Attributes
    ----------
    t_s : ndarray, shape (N,), s
        End time of each control cycle.
    force_true_n, force_obs_n : ndarray, shape (N, 3), N
        Operator's true hand force and the force the controller saw (estimated or sensed).
    velocity_cmd_m_s, velocity_achieved_m_s : ndarray, shape (N, 3), m/s
        Sanitised command and mean achieved velocity over each cycle.
    position_m : ndarray, shape (N, 3), m
        Peg-tip position at the end of each cycle (hole top centre = 0).
    contact_force_n : ndarray, shape (N,), N
        Peak peg-fixture contact force in each cycle.
    phase : list of str
        The operator's planned sub-motion in each cycle.
    reward : ndarray, shape (N,)
        Scalar reward of each cycle.
    success, safety_stop : bool
        Outcome flags.
    assembly_time_s : float or None
        Time of first insertion > 10 mm (None when not assembled).
    assembly_error_mm : float
        Eq. 29 at the end of the trial, mm.
    peak_contact_force_n : float
        Largest contact force of the trial, N.
    meta : dict
        Participant seed, operator parameters, force path, mode, config.
    """

    t_s: np.ndarray
    force_true_n: np.ndarray
    force_obs_n: np.ndarray
    velocity_cmd_m_s: np.ndarray
    velocity_achieved_m_s: np.ndarray
    position_m: np.ndarray
    contact_force_n: np.ndarray
    phase: list[str]
    reward: np.ndarray
    success: bool
    safety_stop: bool
    assembly_time_s: float | None
    assembly_error_mm: float
    peak_contact_force_n: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_cycles(self) -> int:
        """Number of control cycles recorded."""
        return int(self.t_s.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (arrays as nested lists, units in the key names)."""
        return {
            "t_s": self.t_s.tolist(),
            "force_true_n": self.force_true_n.tolist(),
            "force_obs_n": self.force_obs_n.tolist(),
            "velocity_cmd_m_s": self.velocity_cmd_m_s.tolist(),
            "velocity_achieved_m_s": self.velocity_achieved_m_s.tolist(),
            "position_m": self.position_m.tolist(),
            "contact_force_n": self.contact_force_n.tolist(),
            "phase": list(self.phase),
            "reward": self.reward.tolist(),
            "success": bool(self.success),
            "safety_stop": bool(self.safety_stop),
            "assembly_time_s": None if self.assembly_time_s is None else float(self.assembly_time_s),
            "assembly_error_mm": float(self.assembly_error_mm),
            "peak_contact_force_n": float(self.peak_contact_force_n),
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialRecord:
        """Inverse of :meth:`to_dict`."""

        def arr(key: str, width: int | None) -> np.ndarray:
            a = np.asarray(d[key], dtype=np.float64)
            if width is not None:
                a = a.reshape(-1, width)
            return a

        return cls(
            t_s=arr("t_s", None),
            force_true_n=arr("force_true_n", 3),
            force_obs_n=arr("force_obs_n", 3),
            velocity_cmd_m_s=arr("velocity_cmd_m_s", 3),
            velocity_achieved_m_s=arr("velocity_achieved_m_s", 3),
            position_m=arr("position_m", 3),
            contact_force_n=arr("contact_force_n", None),
            phase=[str(p) for p in d["phase"]],
            reward=arr("reward", None),
            success=bool(d["success"]),
            safety_stop=bool(d["safety_stop"]),
            assembly_time_s=None if d["assembly_time_s"] is None else float(d["assembly_time_s"]),
            assembly_error_mm=float(d["assembly_error_mm"]),
            peak_contact_force_n=float(d["peak_contact_force_n"]),
            meta=dict(d.get("meta", {})),
        )

    def save_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON, atomically (temporary file, then rename)."""
        from myocollab.data._atomic import atomic_path

        p = Path(path)
        with atomic_path(p) as tmp:
            tmp.write_text(json.dumps(self.to_dict()) + "\n", encoding="utf-8")
        return p

    @classmethod
    def load_json(cls, path: str | Path) -> TrialRecord:
        """Read a file written by :meth:`save_json`; a malformed file raises ``ValueError`` naming it."""
        p = Path(path)
        try:
            return cls.from_dict(json.loads(p.read_text(encoding="utf-8")))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{p}: not a trial record ({exc.__class__.__name__}: {exc})") from exc

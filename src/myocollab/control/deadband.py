"""Descent deadband: a documented control-path deviation for the insertion (issue 12).

Not in the paper. During the insertion the operator pushes straight down; the peg sits in a hole
with about 0.5 mm of radial clearance and the position servo is stiff, so a lateral command of
~1 mm/s drives it into the wall (a > 50 N contact stop). On the estimated-force path the force
model's lateral error at that posture is of the order of 1-2 N (bias plus cycle-to-cycle noise),
which the paper's controllers (ADC, Eq. 28, and the actor-critic policy) turn into a lateral
velocity. The deadband removes small lateral forces
*while the force is a clear downward push*:

    r      = lateral_n * clip((-F_z - down_n) / down_n, 0, 1)          (deadband radius, N)
    F_xy' = F_xy * max(0, 1 - r / |F_xy|)                              (soft threshold)
    F_z'  = F_z

so it is zero until the push is ``down_n`` strong, full at ``2 down_n``, continuous in F, and a
lateral force of more than ``r`` still passes (reduced by ``r``). The transfer (F_z about -2 N)
and the alignment (|F_z| < 2 N) are untouched at the default ``down_n`` of 4 N. It knows nothing
of the robot's position or the hole; it acts on the force the controller sees, on either path.

:class:`DeadbandController` wraps any controller (``act(force, dforce)``, ``reset()``): it
filters the force and shifts ``dforce`` by the change of the filter's correction, so that
``dforce`` stays the per-cycle difference of the force the controller sees.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["DeadbandController", "DescentDeadband"]


@dataclass(frozen=True)
class DescentDeadband:
    """Soft lateral deadband during a downward push (see the module docstring).

    Attributes
    ----------
    lateral_n : float
        Full deadband radius of the lateral (x, y) force, N (> 0).
    down_n : float
        Downward force at which the deadband starts; full at twice this, N (> 0).
    """

    lateral_n: float
    down_n: float = 4.0

    def __post_init__(self) -> None:
        for name in ("lateral_n", "down_n"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"DescentDeadband.{name} must be a finite number > 0, got {v!r}")

    def apply(self, force_n: np.ndarray) -> np.ndarray:
        """The filtered force, shape (3,) N, from ``force_n`` (3,) N (non-finite input passes unchanged)."""
        f = np.asarray(force_n, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(f)):
            return f.copy()  # the environment's safety rule handles it; never hide a NaN
        r = self.lateral_n * min(max((-f[2] - self.down_n) / self.down_n, 0.0), 1.0)
        out = f.copy()
        lat = float(np.hypot(f[0], f[1]))
        if r > 0:
            out[:2] = f[:2] * (max(0.0, 1.0 - r / lat) if lat > 0 else 0.0)
        return out

    def to_dict(self) -> dict[str, float]:
        """JSON-friendly fields (result metadata)."""
        return {"lateral_n": float(self.lateral_n), "down_n": float(self.down_n)}


class DeadbandController:
    """``inner`` seeing the force through ``deadband`` (``act(force, dforce)`` -> velocity (3,) m/s).

    Parameters
    ----------
    inner : controller
        Any object with ``act(force (3,) N, dforce (3,) N)`` and ``reset()``.
    deadband : DescentDeadband
    """

    def __init__(self, inner: Any, deadband: DescentDeadband) -> None:
        self.inner = inner
        self.deadband = deadband
        self._last_corr = np.zeros(3)

    def reset(self) -> None:
        """Reset the wrapped controller and the filter's memory (start of a trial)."""
        self.inner.reset()
        self._last_corr = np.zeros(3)

    def act(self, force: np.ndarray, dforce: np.ndarray) -> np.ndarray:
        """Velocity command (3,) m/s of ``inner`` on the filtered force and its difference."""
        f = np.asarray(force, dtype=np.float64).reshape(3)
        g = self.deadband.apply(f)
        corr = g - f if np.all(np.isfinite(f)) else np.zeros(3)
        dg = np.asarray(dforce, dtype=np.float64).reshape(3) + corr - self._last_corr
        self._last_corr = corr
        return np.asarray(self.inner.act(g, dg))

    def __getattr__(self, name: str) -> Any:  # counters such as nonfinite_commands_ of the wrapped controller
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

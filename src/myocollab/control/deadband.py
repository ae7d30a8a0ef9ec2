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
:class:`DeadbandObservation` applies the same rule (:func:`deadband_step`) to a training
environment's observation, so a learner can be trained seeing what it sees at evaluation
(``run_assembly_compare(..., deadband_in_training=True)``; a further deviation, off by default).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from myocollab.config import DEADBAND_DOWN_N
from myocollab.control.force_filter import FilteredController, FilteredObservation, filtered_env_factory

__all__ = ["DeadbandController", "DeadbandObservation", "DescentDeadband", "deadband_env_factory", "deadband_step"]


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
    down_n: float = DEADBAND_DOWN_N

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
            out[:2] = f[:2] * (1.0 - r / lat if lat > r else 0.0)  # = max(0, 1 - r/lat), no overflow for tiny lat
        return out

    def to_dict(self) -> dict[str, float]:
        """JSON-friendly fields (result metadata)."""
        return {"lateral_n": float(self.lateral_n), "down_n": float(self.down_n)}

    def initial_state(self) -> np.ndarray:
        """The filter's memory at the start of a trial: no correction yet, zeros (3,) N."""
        return np.zeros(3)

    def step(self, force: np.ndarray, dforce: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One cycle (:func:`deadband_step`); the :class:`~myocollab.control.force_filter.ForceFilter` protocol."""
        return deadband_step(self, force, dforce, state)


def deadband_step(
    deadband: DescentDeadband, force: np.ndarray, dforce: np.ndarray, last_corr: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One cycle of the filter: ``(force', dforce', corr)``, each (3,) N.

    ``force' = deadband.apply(force)``; ``corr = force' - force`` (zeros for a non-finite force);
    ``dforce' = dforce + corr - last_corr``, so ``dforce'`` stays the per-cycle difference of the
    filtered force. ``last_corr`` is the previous cycle's ``corr`` (zeros at the start of a trial).
    The one definition, used by :class:`DeadbandController` and :class:`DeadbandObservation`
    through :meth:`DescentDeadband.step`.
    """
    f = np.asarray(force, dtype=np.float64).reshape(3)
    g = deadband.apply(f)
    corr = g - f if np.all(np.isfinite(f)) else np.zeros(3)
    dg = np.asarray(dforce, dtype=np.float64).reshape(3) + corr - np.asarray(last_corr, dtype=np.float64).reshape(3)
    return g, dg, corr


class DeadbandController(FilteredController):
    """``inner`` seeing the force through ``deadband`` (``act(force, dforce)`` -> velocity (3,) m/s).

    :class:`~myocollab.control.force_filter.FilteredController` with a :class:`DescentDeadband`.

    Parameters
    ----------
    inner : controller
        Any object with ``act(force (3,) N, dforce (3,) N)`` and ``reset()``.
    deadband : DescentDeadband
    """

    def __init__(self, inner: Any, deadband: DescentDeadband) -> None:
        super().__init__(inner, deadband)
        self.deadband = deadband


class DeadbandObservation(FilteredObservation):
    """A Gymnasium env whose observation's force and dforce slices went through ``deadband``.

    :class:`~myocollab.control.force_filter.FilteredObservation` with a :class:`DescentDeadband`:
    an episode sees exactly the ``(force, dforce)`` that :class:`DeadbandController` gives its
    inner controller on the same trial.
    """

    def __init__(self, env: Any, deadband: DescentDeadband) -> None:
        super().__init__(env, deadband)
        self.deadband = deadband


def deadband_env_factory(env_factory: Any, deadband: DescentDeadband) -> Any:
    """An :data:`~myocollab.interfaces.EnvFactory` whose envs are ``env_factory``'s wrapped in :class:`DeadbandObservation`."""
    return filtered_env_factory(env_factory, deadband, DeadbandObservation)

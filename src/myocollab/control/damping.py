"""Derivative damping on a learned controller's command: a documented deviation (issue 12).

Not in the paper. The proposed controller imitates the human follower of the leader-follower
demonstrations, who answers the force with a smoothed admittance and no response to the force's
change. On the estimated-force path the force model's error is slow and, in the early descent,
points away from the hole's axis just when the operator corrects towards it; the policy turns it
into lateral speed without the damping that ADC's derivative term (Eq. 28) gives, and the peg
enters the hole off its axis (the diagnosis in ``docs/results/force_estimated_path.md``). This
wrapper adds ADC's derivative term to the inner controller's command::

    v = v_inner(F, dF) + scale * k_d(F) * dF / dt / 1000        [m/s; k_d in mm/s per N/s]

with ``k_d(F) = 0.2 sqrt(k_p(F))`` of an :class:`~myocollab.control.baselines.AdaptiveAdmittanceController`
fitted to the same demonstrations (:meth:`~myocollab.control.baselines.AdaptiveAdmittanceController.derivative_m_s`,
the one definition), then the safety clamp (``sanitize_velocity``: +-v_max per axis, NaN/inf -> zero).
It sees the force the controller sees (inside the deadband and low-pass wrappers).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.safety import sanitize_velocity

__all__ = ["DampedController", "is_damping_scale"]


def is_damping_scale(scale: object) -> bool:
    """Whether ``scale`` is a valid multiplier of the derivative term: a finite number > 0 (not a bool).

    The one check, used by :class:`DampedController`, ``run_assembly_compare(policy_damping=...)``
    and the CLI's ``--policy-damping``, each with its own message.
    """
    return (isinstance(scale, (int, float)) and not isinstance(scale, bool) and math.isfinite(scale)
            and scale > 0)


class DampedController:
    """``inner``'s command plus ``scale`` times ADC's derivative term (see the module docstring).

    Parameters
    ----------
    inner : controller
        Any object with ``act(force (3,) N, dforce (3,) N) -> velocity (3,) m/s`` and ``reset()``.
    adc : AdaptiveAdmittanceController
        Supplies ``k_d(F)`` and the control cycle ``dt``.
    scale : float
        Multiplier of the derivative term (finite, > 0; 1 = ADC's own term).
    """

    def __init__(self, inner: Any, adc: AdaptiveAdmittanceController, scale: float = 1.0) -> None:
        if not is_damping_scale(scale):
            raise ValueError(f"DampedController: scale must be a finite number > 0, got {scale!r}")
        self.inner = inner
        self.adc = adc
        self.scale = float(scale)
        self.name = str(getattr(inner, "name", "controller"))

    def reset(self) -> None:
        """Reset the inner controller (the damping itself is stateless)."""
        self.inner.reset()

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Velocity (3,) m/s: the inner command plus the damping term, clamped; zero if either is non-finite."""
        f = np.asarray(force_n, dtype=np.float64).reshape(3)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(3)
        v = np.asarray(self.inner.act(f, df), dtype=np.float64).reshape(3) + self.scale * self.adc.derivative_m_s(f, df)
        return sanitize_velocity(v, self.adc.v_max_m_s).velocity_m_s

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly description (result metadata)."""
        return {"scale": self.scale, "adc": self.adc.to_json()}

    def __getattr__(self, name: str) -> Any:  # counters such as nonfinite_commands_ of the inner controller
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

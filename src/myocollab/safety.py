"""The velocity sanitiser that every path able to command motion goes through.

One function, used by the Gymnasium environment's action boundary, the controllers'
evaluation loop and the runtime safety layer (``runtime.safety``), so the clamp and the
NaN/inf rule are written once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from myocollab.config import V_MAX_M_S


@dataclass(frozen=True)
class SanitizedVelocity:
    """Result of :func:`sanitize_velocity`.

    Attributes
    ----------
    velocity_m_s : ndarray, shape (3,), m/s
        Safe command: finite and within +-v_max per axis.
    nonfinite : bool
        The request held NaN or inf; the command was replaced by zero velocity.
    clamped : bool
        At least one axis was clipped to +-v_max.
    """

    velocity_m_s: np.ndarray
    nonfinite: bool
    clamped: bool


def sanitize_velocity(velocity_m_s: np.ndarray, v_max_m_s: float = V_MAX_M_S) -> SanitizedVelocity:
    """Clamp a velocity request per axis and refuse non-finite values.

    Parameters
    ----------
    velocity_m_s : array_like, shape (3,), m/s
        Requested end-effector velocity.
    v_max_m_s : float
        Per-axis limit, m/s (> 0).

    Returns
    -------
    SanitizedVelocity
        Zero velocity when any element is NaN/inf (the whole command is dropped, not just the
        bad axis); otherwise the request clipped to ``[-v_max, v_max]``.
    """
    if not v_max_m_s > 0:
        raise ValueError(f"v_max_m_s must be > 0, got {v_max_m_s}")
    v = np.asarray(velocity_m_s, dtype=np.float64).reshape(-1)
    if v.shape != (3,):
        raise ValueError(f"velocity must have shape (3,), got {np.shape(velocity_m_s)}")
    if not np.all(np.isfinite(v)):
        return SanitizedVelocity(np.zeros(3), nonfinite=True, clamped=False)
    clipped = np.clip(v, -v_max_m_s, v_max_m_s)
    return SanitizedVelocity(clipped, nonfinite=False, clamped=bool(np.any(clipped != v)))

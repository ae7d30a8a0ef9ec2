"""The one safety rule of every path able to command motion.

:class:`SafetyRule` is used, as the same class with the same limits, by the Gymnasium environment
(``sim.assembly.env``: training and the controllers' evaluation loop, which steps the env) and by
the runtime safety layer (``runtime.safety.SafetyLayer``), so a controller is trained under the rule
it will run under. Its parts, each a method the caller invokes when the information arrives:

* :meth:`SafetyRule.check_contact`: a contact force magnitude not ``<= f_stop_n`` (also NaN)
  latches :attr:`Stop.CONTACT`;
* :meth:`SafetyRule.check_force`: a force estimate with ``|F| > f_stop_n`` latches
  :attr:`Stop.FORCE`; a non-finite estimate sets :attr:`Stop.NONFINITE_FORCE` until the next
  finite one (zero command meanwhile);
* :meth:`SafetyRule.check_fresh`: a stream without a fresh sample for ``watchdog_cycles`` cycles in
  a row sets :attr:`Stop.WATCHDOG` (clears itself on the next fresh sample);
* :meth:`SafetyRule.command`: the velocity to send: zero while any stopping flag is set, zero for a
  NaN/inf request (:attr:`Stop.NONFINITE_VELOCITY`), otherwise clamped per axis to +-``v_max_m_s``
  (:attr:`Stop.CLAMPED`).

Latched stops stay until :meth:`SafetyRule.reset` (a new episode, an operator re-enabling motion).
The runtime adds what only a live loop has (operator stop, input faults, deadline overruns,
logging) on top, through ``hold`` bits and :meth:`SafetyRule.latch`.

Every method is scalar math on Python floats and plain ``int`` flags: no array or dataclass is
built per call (``command`` writes into the caller's buffer).

:func:`sanitize_velocity` is the stateless clamp alone, for code that shapes a velocity without
commanding it (controllers, the simulated protocol).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag

import numpy as np
from numpy.typing import ArrayLike

from myocollab.config import F_STOP_N, V_MAX_M_S, WATCHDOG_CYCLES, SafetyLimits


class Stop(IntFlag):
    """Why a cycle's command was changed (bit flags, stored per cycle in runtime recordings)."""

    NONE = 0
    OPERATOR = 1
    FORCE = 2
    CONTACT = 4
    FAULT = 8
    WATCHDOG = 16
    OVERRUN = 32
    NONFINITE_FORCE = 64
    NONFINITE_VELOCITY = 128
    CLAMPED = 256


#: Reasons that stay until :meth:`SafetyRule.reset`.
LATCHING = Stop.OPERATOR | Stop.FORCE | Stop.CONTACT | Stop.FAULT
#: Reasons that zero the command (CLAMPED only limits it).
STOPPING = LATCHING | Stop.WATCHDOG | Stop.OVERRUN | Stop.NONFINITE_FORCE | Stop.NONFINITE_VELOCITY

# plain ints for the hot path (IntFlag arithmetic is slow)
_STOPPING = int(STOPPING)
_FORCE, _CONTACT = int(Stop.FORCE), int(Stop.CONTACT)
_WATCHDOG, _CLAMPED = int(Stop.WATCHDOG), int(Stop.CLAMPED)
_NONFINITE_FORCE, _NONFINITE_VELOCITY = int(Stop.NONFINITE_FORCE), int(Stop.NONFINITE_VELOCITY)
_isfinite = math.isfinite


def _floats3(v: ArrayLike, what: str) -> list[float]:
    """``v`` (shape (3,) after flattening) as three Python floats."""
    if type(v) is np.ndarray and v.shape == (3,):
        return v.tolist()  # type: ignore[no-any-return]
    flat = np.asarray(v, dtype=np.float64).reshape(-1).tolist()
    if len(flat) != 3:
        raise ValueError(f"{what} must have shape (3,), got {np.shape(v)}")
    return flat  # type: ignore[no-any-return]


def vector_norm(v: ArrayLike) -> float:
    """Euclidean norm of a (3,) vector as a float (NaN when an element is NaN, inf with inf)."""
    if type(v) is np.ndarray and v.shape == (3,):
        x, y, z = v.tolist()
        return math.sqrt(x * x + y * y + z * z)
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    return math.sqrt(float(a @ a))


def _clamp3(x: float, y: float, z: float, v: float) -> tuple[float, float, float]:
    """Each of the finite ``x, y, z`` clipped to ``[-v, v]``: the clamp, written once."""
    return (
        v if x > v else (-v if x < -v else x),
        v if y > v else (-v if y < -v else y),
        v if z > v else (-v if z < -v else z),
    )


class SafetyRule:
    """The safety rule shared by the environment, the evaluation loop and the runtime.

    Parameters
    ----------
    v_max_m_s : float
        Per-axis velocity clamp, m/s (> 0).
    f_stop_n : float
        Force magnitude (estimated or contact) that latches a stop, N (> 0).
    watchdog_cycles : int
        Cycles in a row without a fresh sample on a stream that stop motion (>= 1).

    Attributes
    ----------
    latched : int
        :class:`Stop` bits latched so far (plain int).
    stale_cycles : dict of str -> int
        Cycles in a row without a fresh sample, per stream.
    force_norm_n, contact_norm_n : float
        Last magnitudes checked, N.
    """

    __slots__ = (
        "v_max_m_s", "f_stop_n", "watchdog_cycles", "latched", "stale_cycles", "force_norm_n",
        "contact_norm_n", "_inputs",
    )

    def __init__(
        self, v_max_m_s: float = V_MAX_M_S, f_stop_n: float = F_STOP_N, watchdog_cycles: int = WATCHDOG_CYCLES
    ) -> None:
        SafetyLimits(v_max_m_s, f_stop_n, watchdog_cycles)  # validates the three
        self.v_max_m_s = float(v_max_m_s)
        self.f_stop_n = float(f_stop_n)
        self.watchdog_cycles = int(watchdog_cycles)
        self.stale_cycles: dict[str, int] = {}
        self.reset()

    @classmethod
    def from_limits(cls, limits: SafetyLimits) -> SafetyRule:
        """The rule of :class:`~myocollab.config.SafetyLimits` ``limits``."""
        return cls(limits.v_max_m_s, limits.f_stop_n, limits.watchdog_cycles)

    @property
    def limits(self) -> SafetyLimits:
        """The limits of this rule (compare two rules with ``a.limits == b.limits``)."""
        return SafetyLimits(self.v_max_m_s, self.f_stop_n, self.watchdog_cycles)

    def reset(self) -> None:
        """Clear latched stops, stale counters and the non-finite flag."""
        self.latched = 0
        self.stale_cycles.clear()
        self._inputs = 0
        self.force_norm_n = 0.0
        self.contact_norm_n = 0.0

    def latch(self, reason: int) -> None:
        """Latch ``reason`` (:class:`Stop` bits) until :meth:`reset`."""
        self.latched |= int(reason)

    # ------------------------------------------------------------------ inputs
    def check_contact(self, contact_norm_n: float) -> bool:
        """Latch :attr:`Stop.CONTACT` unless ``contact_norm_n`` (N) is ``<= f_stop_n`` (NaN stops).

        Returns whether the contact stop is latched.
        """
        self.contact_norm_n = contact_norm_n
        if not contact_norm_n <= self.f_stop_n:
            self.latched |= _CONTACT
        return bool(self.latched & _CONTACT)

    def check_force(self, force_n: ArrayLike, *, latch: bool = True) -> float:
        """Judge the force estimate ``force_n`` (3,) N the controller acts on; returns ``|F|``.

        A finite ``|F| > f_stop_n`` latches :attr:`Stop.FORCE` (unless ``latch`` is False); a
        non-finite estimate sets :attr:`Stop.NONFINITE_FORCE` until the next finite one.
        """
        n = vector_norm(force_n)
        self.force_norm_n = n
        if _isfinite(n):
            self._inputs &= ~_NONFINITE_FORCE
            if latch and n > self.f_stop_n:
                self.latched |= _FORCE
        else:
            self._inputs |= _NONFINITE_FORCE
        return n

    def check_fresh(self, stream: str, fresh: bool) -> int:
        """Count cycles without a fresh sample on ``stream``; returns the count (0 when fresh)."""
        n = 0 if fresh else self.stale_cycles.get(stream, 0) + 1
        self.stale_cycles[stream] = n
        return n

    def flags(self, hold: int = 0) -> int:
        """:class:`Stop` bits in force now (latched, non-finite force, watchdog) plus ``hold``."""
        flags = self.latched | self._inputs | hold
        wd = self.watchdog_cycles
        for n in self.stale_cycles.values():
            if n >= wd:
                flags |= _WATCHDOG
                break
        return flags

    # ------------------------------------------------------------------ output
    def command(self, request_m_s: ArrayLike, out: np.ndarray, hold: int = 0) -> int:
        """Write the safe command for ``request_m_s`` (3,) m/s into ``out`` (3,) float64.

        Parameters
        ----------
        request_m_s : array_like, shape (3,), m/s
            The controller's request (anything, NaN included).
        out : ndarray, shape (3,), float64
            Receives the command: zero while a stopping flag is set or for a NaN/inf request,
            else the request clamped to +-``v_max_m_s`` per axis.
        hold : int
            Extra stopping :class:`Stop` bits of the caller (operator, overrun ...).

        Returns
        -------
        int
            All :class:`Stop` bits of this command.
        """
        flags = self.flags(hold)
        x, y, z = _floats3(request_m_s, "velocity")
        if not (_isfinite(x) and _isfinite(y) and _isfinite(z)):
            flags |= _NONFINITE_VELOCITY
        else:
            cx, cy, cz = _clamp3(x, y, z, self.v_max_m_s)
            if cx != x or cy != y or cz != z:
                flags |= _CLAMPED
            if not flags & _STOPPING:
                out[0] = cx
                out[1] = cy
                out[2] = cz
                return flags
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        return flags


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
    """Clamp a velocity request per axis and refuse non-finite values (the clamp of :class:`SafetyRule`).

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
    x, y, z = _floats3(velocity_m_s, "velocity")
    if not (_isfinite(x) and _isfinite(y) and _isfinite(z)):
        return SanitizedVelocity(np.zeros(3), nonfinite=True, clamped=False)
    c = _clamp3(x, y, z, v_max_m_s)
    return SanitizedVelocity(np.array(c), nonfinite=False, clamped=c != (x, y, z))

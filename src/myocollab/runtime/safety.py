"""The safety layer between the controller and the robot, independent of the policy.

Every cycle the loop hands the controller's request and what it knows about the inputs to
:meth:`SafetyLayer.decide`, which returns the command to send. The rules, in order:

* **latched stops** (stay until :meth:`SafetyLayer.reset`): the operator pressed stop (key,
  SIGINT, SIGTERM), the estimated force or the robot's contact force exceeded ``f_stop_n`` in
  magnitude, or an input fault happened (a stream lost its publisher or changed its channel
  count);
* **watchdog** (clears itself): no fresh sample on a required stream for ``watchdog_cycles``
  cycles in a row;
* **deadline policy** (clears itself): under ``"stop-after"``, ``max_consecutive_overruns``
  late cycles in a row command zero until a cycle finishes on time;
* a non-finite force estimate commands zero for that cycle;
* otherwise the request goes through :func:`myocollab.safety.sanitize_velocity` (per-axis clamp
  to +-v_max, NaN/inf -> zero), the one shared rule.

Every transition into a stop is logged once with its reason.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass
from enum import IntFlag

import numpy as np

from myocollab.runtime.config import SafetyConfig
from myocollab.safety import sanitize_velocity

log = logging.getLogger("myocollab.runtime")


class Stop(IntFlag):
    """Why a cycle's command was changed (bit flags, stored per cycle in recordings)."""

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


#: Reasons that stay until :meth:`SafetyLayer.reset`.
LATCHING = Stop.OPERATOR | Stop.FORCE | Stop.CONTACT | Stop.FAULT
#: Reasons that zero the command (CLAMPED only limits it).
STOPPING = LATCHING | Stop.WATCHDOG | Stop.OVERRUN | Stop.NONFINITE_FORCE | Stop.NONFINITE_VELOCITY
_TRANSIENT = int(Stop.WATCHDOG | Stop.OVERRUN | Stop.NONFINITE_FORCE | Stop.NONFINITE_VELOCITY)
_STOPPING = int(STOPPING)
_WATCHDOG, _OVERRUN, _CLAMPED = int(Stop.WATCHDOG), int(Stop.OVERRUN), int(Stop.CLAMPED)
_NONFINITE_FORCE, _NONFINITE_VELOCITY = int(Stop.NONFINITE_FORCE), int(Stop.NONFINITE_VELOCITY)


@dataclass(frozen=True)
class SafetyDecision:
    """The command for one cycle and why it is what it is.

    Attributes
    ----------
    velocity_m_s : ndarray, shape (3,), m/s
        Finite, within +-v_max per axis; zero when :attr:`stopped`.
    flags : Stop
        All reasons active this cycle.
    stopped : bool
        Motion is stopped this cycle.
    newly_stopped : bool
        This cycle entered the stopped state (the loop then calls ``Robot.stop``).
    """

    velocity_m_s: np.ndarray
    flags: Stop
    stopped: bool
    newly_stopped: bool


class OperatorStop:
    """A thread- and signal-safe stop button.

    :meth:`trigger` may be called from a signal handler, a key-listener thread or a test; the
    loop polls :attr:`triggered` each cycle and the safety layer latches it.
    """

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def trigger(self, reason: str = "operator stop") -> None:
        if not self._event.is_set():
            self.reason = reason
        self._event.set()

    @property
    def triggered(self) -> bool:
        return self._event.is_set()

    def clear(self) -> None:
        self._event.clear()
        self.reason = ""


class SafetyLayer:
    """Turns the controller's request into a safe command (see the module docstring).

    Parameters
    ----------
    config : SafetyConfig
        Limits and policies.
    """

    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.config = config or SafetyConfig()
        self.reset()

    def reset(self) -> None:
        """Clear every latched stop and counter (an operator re-enabling motion)."""
        self.latched = Stop.NONE
        self.latch_message = ""
        self.stale_cycles: dict[str, int] = {}
        self._was_stopped = False
        self._active_logged = 0
        self._stop_after = self.config.deadline_policy == "stop-after"

    def latch(self, reason: Stop, message: str) -> None:
        """Latch ``reason`` (e.g. an input fault seen by the loop) with a log line."""
        if not (self.latched & reason):
            log.error("SAFETY STOP (latched): %s", message)
            if not self.latch_message:
                self.latch_message = message
        self.latched |= reason

    def decide(
        self,
        requested_m_s: np.ndarray,
        *,
        fresh: dict[str, bool],
        force_n: np.ndarray,
        contact_force_n: np.ndarray,
        late_streak: int,
        operator_stop: bool,
    ) -> SafetyDecision:
        """The command for this cycle.

        Parameters
        ----------
        requested_m_s : ndarray, shape (3,), m/s
            The controller's request (may be anything, including NaN).
        fresh : dict of str -> bool
            Per required stream: a new valid sample arrived this cycle.
        force_n : ndarray, shape (K,), N
            The force estimate used by the controller.
        contact_force_n : ndarray, shape (3,), N
            The robot's measured contact force.
        late_streak : int
            Cycles in a row (ending with the previous one) that missed their deadline.
        operator_stop : bool
            The stop button is pressed.
        """
        cfg = self.config
        if operator_stop:
            self.latch(Stop.OPERATOR, "operator stop")
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        f_norm = math.sqrt(float(f @ f))  # NaN when any element is NaN, inf with inf
        finite_force = math.isfinite(f_norm)
        if finite_force and f_norm > cfg.f_stop_n:
            self.latch(Stop.FORCE, f"estimated force |F| = {f_norm:.1f} N exceeds {cfg.f_stop_n:g} N")
        c = np.asarray(contact_force_n, dtype=np.float64).reshape(-1)
        c_norm = math.sqrt(float(c @ c))
        if not c_norm <= cfg.f_stop_n:  # also NaN: an unknown contact force stops
            self.latch(Stop.CONTACT, f"contact force |F| = {c_norm:.1f} N exceeds {cfg.f_stop_n:g} N")
        flags = int(self.latched)  # plain ints in the hot path (IntFlag arithmetic is slow)
        stale_names = []
        for name, ok in fresh.items():
            n = 0 if ok else self.stale_cycles.get(name, 0) + 1
            self.stale_cycles[name] = n
            if n >= cfg.watchdog_cycles:
                stale_names.append(f"{name} ({n} cycles)")
        if stale_names:
            flags |= _WATCHDOG
        if self._stop_after and late_streak >= cfg.max_consecutive_overruns:
            flags |= _OVERRUN
        if not finite_force:
            flags |= _NONFINITE_FORCE
        sanitized = sanitize_velocity(requested_m_s, cfg.v_max_m_s)
        if sanitized.nonfinite:
            flags |= _NONFINITE_VELOCITY
        if sanitized.clamped:
            flags |= _CLAMPED
        stopped = bool(flags & _STOPPING)
        transient = flags & _TRANSIENT
        if transient != self._active_logged:
            self._log_transitions(transient, stale_names, late_streak)
        newly = stopped and not self._was_stopped
        self._was_stopped = stopped
        v = np.zeros(3) if stopped else sanitized.velocity_m_s
        return SafetyDecision(v, Stop(flags), stopped, newly)

    def _log_transitions(self, transient: int, stale: list[str], late_streak: int) -> None:
        started = Stop(transient & ~self._active_logged)
        ended = Stop(self._active_logged & ~transient)
        if started & Stop.WATCHDOG:
            log.warning("SAFETY STOP (watchdog): no fresh sample from %s", ", ".join(stale))
        if started & Stop.OVERRUN:
            log.warning("SAFETY STOP (deadline): %d cycles in a row missed their deadline", late_streak)
        if started & Stop.NONFINITE_FORCE:
            log.warning("SAFETY STOP: force estimate is NaN/inf; commanding zero velocity")
        if started & Stop.NONFINITE_VELOCITY:
            log.warning("SAFETY STOP: controller returned a NaN/inf velocity; commanding zero velocity")
        for reason in (Stop.WATCHDOG, Stop.OVERRUN, Stop.NONFINITE_FORCE, Stop.NONFINITE_VELOCITY):
            if ended & reason:
                log.info("safety: %s cleared", reason.name)
        self._active_logged = int(transient)

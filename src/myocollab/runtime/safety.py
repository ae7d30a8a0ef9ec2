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
* otherwise the request is clamped per axis to +-v_max (NaN/inf -> zero).

The force, contact, watchdog, non-finite and clamp rules are :class:`myocollab.safety.SafetyRule`,
the same object the Gymnasium environment (and so training and the evaluation loop) applies; this
layer adds the operator stop, input faults, the deadline policy and the log lines.

Every transition into a stop is logged once with its reason.
"""

from __future__ import annotations

import logging

import numpy as np

from myocollab.runtime.config import SafetyConfig
from myocollab.safety import LATCHING, STOPPING, SafetyRule, Stop, vector_norm

__all__ = ["LATCHING", "STOPPING", "OperatorStop", "SafetyDecision", "SafetyLayer", "Stop"]

log = logging.getLogger("myocollab.runtime")

_TRANSIENT = int(Stop.WATCHDOG | Stop.OVERRUN | Stop.NONFINITE_FORCE | Stop.NONFINITE_VELOCITY)
_STOPPING = int(STOPPING)
_OVERRUN, _OPERATOR = int(Stop.OVERRUN), int(Stop.OPERATOR)
_FORCE, _CONTACT = int(Stop.FORCE), int(Stop.CONTACT)
#: int -> Stop, filled as combinations occur (building an IntFlag costs ~1 us per cycle)
_STOP_OF: dict[int, Stop] = {}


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

    __slots__ = ("velocity_m_s", "flags", "stopped", "newly_stopped")

    def __init__(self, velocity_m_s: np.ndarray, flags: Stop, stopped: bool, newly_stopped: bool) -> None:
        self.velocity_m_s = velocity_m_s
        self.flags = flags
        self.stopped = stopped
        self.newly_stopped = newly_stopped

    def __repr__(self) -> str:
        return (
            f"SafetyDecision(velocity_m_s={self.velocity_m_s!r}, flags={self.flags!r}, "
            f"stopped={self.stopped}, newly_stopped={self.newly_stopped})"
        )


class OperatorStop:
    """A thread- and signal-safe stop button.

    :meth:`trigger` may be called from a signal handler, a key-listener thread or a test; the
    loop polls :attr:`triggered` each cycle and the safety layer latches it.
    """

    def __init__(self) -> None:
        #: The button is pressed (a plain attribute: the loop reads it twice per cycle without a
        #: call, and a single assignment is atomic, so a signal handler or thread may set it;
        #: set only by :meth:`trigger` and :meth:`clear`).
        self.triggered = False
        self.reason = ""

    def trigger(self, reason: str = "operator stop") -> None:
        if not self.triggered:
            self.reason = reason
        self.triggered = True

    def clear(self) -> None:
        self.triggered = False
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
        cfg = self.config
        #: The shared rule (:class:`myocollab.safety.SafetyRule`), the environment's too.
        self.rule = SafetyRule(cfg.v_max_m_s, cfg.f_stop_n, cfg.watchdog_cycles)
        self.reset()

    def reset(self) -> None:
        """Clear every latched stop and counter (an operator re-enabling motion)."""
        self.rule.reset()
        self.latch_message = ""
        self._was_stopped = False
        self._active_logged = 0
        self._stop_after = self.config.deadline_policy == "stop-after"

    @property
    def latched(self) -> int:
        """:class:`Stop` bits latched so far (plain int)."""
        return self.rule.latched

    @property
    def stale_cycles(self) -> dict[str, int]:
        """Cycles in a row without a fresh sample, per stream."""
        return self.rule.stale_cycles

    def latch(self, reason: Stop, message: str) -> None:
        """Latch ``reason`` (e.g. an input fault seen by the loop) with a log line."""
        if not (self.rule.latched & reason):
            log.error("SAFETY STOP (latched): %s", message)
            if not self.latch_message:
                self.latch_message = message
        self.rule.latch(reason)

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
        rule = self.rule
        if operator_stop and not rule.latched & _OPERATOR:
            self.latch(Stop.OPERATOR, "operator stop")
        before = rule.latched
        rule.check_contact(vector_norm(contact_force_n))  # NaN contact: an unknown contact force stops
        rule.check_force(force_n)
        if rule.latched != before:
            self._log_latches(rule.latched & ~before)
        check_fresh = rule.check_fresh
        for name, ok in fresh.items():
            check_fresh(name, ok)
        hold = _OVERRUN if self._stop_after and late_streak >= self.config.max_consecutive_overruns else 0
        out = np.empty(3)  # a new array: the loop hands it to the robot and the sinks
        flags = rule.command(requested_m_s, out, hold)
        stopped = bool(flags & _STOPPING)
        transient = flags & _TRANSIENT
        if transient != self._active_logged:
            self._log_transitions(transient, late_streak)
        newly = stopped and not self._was_stopped
        self._was_stopped = stopped
        flag = _STOP_OF.get(flags)
        if flag is None:
            flag = _STOP_OF[flags] = Stop(flags)
        return SafetyDecision(out, flag, stopped, newly)

    def _log_latches(self, new: int) -> None:
        rule, lim = self.rule, self.config.f_stop_n
        for bit, message in (
            (_FORCE, f"estimated force |F| = {rule.force_norm_n:.1f} N exceeds {lim:g} N"),
            (_CONTACT, f"contact force |F| = {rule.contact_norm_n:.1f} N exceeds {lim:g} N"),
        ):
            if new & bit:
                log.error("SAFETY STOP (latched): %s", message)
                if not self.latch_message:
                    self.latch_message = message

    def _log_transitions(self, transient: int, late_streak: int) -> None:
        wd = self.config.watchdog_cycles
        stale = [f"{name} ({n} cycles)" for name, n in self.rule.stale_cycles.items() if n >= wd]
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

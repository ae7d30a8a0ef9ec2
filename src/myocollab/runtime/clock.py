"""Clocks that drive the online loop: the real one and a fake one for tests.

The loop never calls ``time`` itself; it asks an injected :class:`Clock`, so tests step time
deterministically and replay runs as fast as the computation allows.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    """Monotonic time source with a sleep."""

    def now(self) -> float:
        """Current time, s (monotonic; the origin is arbitrary)."""
        ...

    def sleep_until(self, t_s: float) -> None:
        """Return at (or as soon as possible after) time ``t_s``; return at once if it has passed."""


class PerfClock:
    """Wall clock: :func:`time.perf_counter`, sleeping with a short final spin.

    Parameters
    ----------
    spin_s : float
        The last ``spin_s`` seconds before a deadline are spent polling instead of sleeping,
        which keeps 1 ms cycles on time despite the scheduler's sleep granularity.
    """

    def __init__(self, spin_s: float = 2e-4) -> None:
        self.spin_s = float(spin_s)

    #: Cycles up to this length spin through their whole slack (:meth:`for_cycle`), s.
    SPIN_WHOLE_CYCLE_S = 2e-3

    @classmethod
    def for_cycle(cls, cycle_s: float, realtime: bool = False) -> PerfClock:
        """The clock for a loop of period ``cycle_s``.

        On the normal scheduler, cycles of at most :attr:`SPIN_WHOLE_CYCLE_S` never sleep (the
        whole slack is spent polling, one core busy: a sleeping process gives its core away and
        comes back milliseconds late, or to cold caches, whenever other jobs run; at 1 ms and
        load ~2 this turned 49-73 deadline misses in 3000 cycles into 5-6, ``docs/runtime.md``);
        longer cycles sleep and spin the last 0.2 ms.

        With ``realtime`` (the loop's thread on ``SCHED_FIFO``, ``runtime.realtime``) every cycle
        sleeps and spins the last 0.2 ms: a real-time thread is woken on time anyway, and one
        that never sleeps is throttled by the kernel (~50 ms stalls per second, measured).
        """
        if realtime:
            return cls(spin_s=2e-4)
        return cls(spin_s=float(cycle_s) if cycle_s <= cls.SPIN_WHOLE_CYCLE_S else 2e-4)

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, t_s: float) -> None:
        remaining = t_s - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < t_s:
            pass


class FakeClock:
    """A clock that moves only when told to (tests, replay).

    Parameters
    ----------
    t0_s : float
        Start time, s.

    Notes
    -----
    :meth:`sleep_until` jumps to the target; :meth:`advance` simulates computation time (a test
    controller can call it to make a cycle overrun its deadline).
    """

    def __init__(self, t0_s: float = 0.0) -> None:
        self.t_s = float(t0_s)

    def now(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        """Move time forward by ``dt_s`` (>= 0) seconds."""
        if dt_s < 0:
            raise ValueError(f"FakeClock.advance needs dt_s >= 0, got {dt_s}")
        self.t_s += float(dt_s)

    def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, float(t_s))

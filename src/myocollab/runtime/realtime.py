"""Real-time scheduling of the loop's thread: SCHED_FIFO priority, CPU pinning, locked memory.

A loop with a person beside the robot should not wait for other programs. Under Linux's default
scheduler (CFS) a process that sleeps between cycles shares its core with whatever else runs and
is woken when the scheduler sees fit; at a 1 ms cycle on a loaded 2-core machine that costs
tens of deadline misses a minute, whatever the loop computes. The usual remedy (ros2_control,
Orocos, EtherCAT masters) is a real-time scheduling class for the control thread:

* ``SCHED_FIFO`` at ``priority`` (1-99): the thread runs whenever it is ready, preempting every
  normal process, and is woken from its sleep on time;
* CPU affinity (``cpu``): the thread stays on one core (its caches stay warm, nothing migrates it);
* ``mlockall`` (``lock_memory``): no page of the process is swapped or lazily faulted in mid-cycle.

Measured on this project's 2-core machine (``docs/results/runtime_bench.md``).

.. warning::
   A ``SCHED_FIFO`` thread that never sleeps starves the other processes of its core; Linux's
   real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) then takes the
   core away for ~50 ms per second, which is far worse than a normal scheduler. Under real-time
   scheduling the loop's clock therefore sleeps through the slack and spins only the last 0.2 ms
   (``PerfClock.for_cycle(..., realtime=True)``), instead of spinning whole 1 ms cycles.

Linux only. Raising the policy needs root, ``CAP_SYS_NICE`` or an ``rtprio`` limit
(``/etc/security/limits.conf``: ``@realtime - rtprio 90`` and ``- memlock unlimited``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
from dataclasses import dataclass, field
from types import TracebackType

from myocollab.runtime.config import RealtimeConfig

log = logging.getLogger("myocollab.runtime")

_MCL_CURRENT, _MCL_FUTURE = 1, 2


class RealtimeUnavailable(RuntimeError):
    """Real-time scheduling was required but the system refused it (the reason is in the message)."""


@dataclass
class RealtimeStatus:
    """What :class:`realtime_scheduling` applied (stored in run summaries).

    Attributes
    ----------
    policy : str
        ``"SCHED_FIFO"`` or ``"SCHED_OTHER"`` (normal).
    priority : int
        The FIFO priority in force (0 when normal).
    cpus : list of int
        The thread's CPU affinity while running.
    memory_locked : bool
        ``mlockall`` succeeded.
    refused : list of str
        What the system refused and why (empty when everything asked for was applied).
    """

    policy: str = "SCHED_OTHER"
    priority: int = 0
    cpus: list[int] = field(default_factory=list)
    memory_locked: bool = False
    refused: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, object]:
        return {
            "policy": self.policy,
            "priority": self.priority,
            "cpus": list(self.cpus),
            "memory_locked": self.memory_locked,
            "refused": list(self.refused),
        }


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name or "libc.so.6", use_errno=True)
    except OSError:
        return None


class realtime_scheduling:
    """Context manager: the calling thread runs under ``config`` inside the block, as before after it.

    Parameters
    ----------
    config : RealtimeConfig
        What to apply; with ``priority == 0`` nothing is changed (and nothing is refused).

    Attributes
    ----------
    status : RealtimeStatus
        What was applied (after ``__enter__``).

    Raises
    ------
    RealtimeUnavailable
        On entry, when ``config.required`` and the system refused any part (the previous state
        is restored first). Without ``required`` each refusal is logged as a warning and listed
        in :attr:`RealtimeStatus.refused`.
    """

    def __init__(self, config: RealtimeConfig) -> None:
        self.config = config
        self.status = RealtimeStatus()
        self._saved_policy: tuple[int, int] | None = None
        self._saved_cpus: set[int] | None = None
        self._locked = False

    def __enter__(self) -> RealtimeStatus:
        cfg = self.config
        st = self.status
        if hasattr(os, "sched_getaffinity"):
            st.cpus = sorted(os.sched_getaffinity(0))
        if not cfg.enabled:
            return st
        if not hasattr(os, "sched_setscheduler"):
            st.refused.append("real-time scheduling needs Linux (os.sched_setscheduler is missing)")
            return self._finish_enter()
        self._saved_policy = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.priority))
            st.policy, st.priority = "SCHED_FIFO", cfg.priority
        except (PermissionError, OSError) as exc:
            self._saved_policy = None
            st.refused.append(
                f"SCHED_FIFO priority {cfg.priority} refused ({exc.__class__.__name__}: {exc}); run as root, "
                "grant CAP_SYS_NICE or set an rtprio limit, or set realtime.priority = 0"
            )
        if cfg.cpu >= 0:
            self._saved_cpus = set(os.sched_getaffinity(0))
            try:
                os.sched_setaffinity(0, {cfg.cpu})
                st.cpus = [cfg.cpu]
            except OSError as exc:
                self._saved_cpus = None
                st.refused.append(
                    f"pinning to CPU {cfg.cpu} refused ({exc}); this process may use CPUs {sorted(os.sched_getaffinity(0))}"
                )
        if cfg.lock_memory:
            libc = _libc()
            if libc is None:
                st.refused.append("mlockall unavailable (libc not found)")
            elif libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
                err = ctypes.get_errno()
                st.refused.append(
                    f"mlockall refused ({os.strerror(err)}); raise the memlock limit (ulimit -l) or set "
                    "realtime.lock_memory = false"
                )
            else:
                self._locked = True
                st.memory_locked = True
        return self._finish_enter()

    def _finish_enter(self) -> RealtimeStatus:
        st = self.status
        if st.refused:
            if self.config.required:
                self._restore()
                raise RealtimeUnavailable("; ".join(st.refused))
            for reason in st.refused:
                log.warning("real-time scheduling: %s", reason)
        if st.policy == "SCHED_FIFO":
            log.info("loop thread on SCHED_FIFO priority %d, CPUs %s, memory locked: %s", st.priority, st.cpus, st.memory_locked)
        return st

    def _restore(self) -> None:
        if self._locked:
            libc = _libc()
            if libc is not None:
                libc.munlockall()
            self._locked = False
        if self._saved_cpus is not None:
            os.sched_setaffinity(0, self._saved_cpus)
            self._saved_cpus = None
        if self._saved_policy is not None:
            policy, prio = self._saved_policy
            os.sched_setscheduler(0, policy, os.sched_param(prio))
            self._saved_policy = None

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._restore()

"""Input sources of the online loop and the guard that vets every chunk they deliver.

A :class:`SampleSource` hands over, without blocking, whatever samples arrived since the last
call. LSL inlets (``runtime.lsl``), in-memory arrays paced by a clock (:class:`ArraySource`,
for benchmarks and tests), scripted fakes (:class:`ScriptedSource`) and logged sessions
(``runtime.replay``) all implement it. :class:`InputGuard` turns a raw chunk into samples the
estimator may consume: it drops repeated or out-of-order timestamps and non-finite rows, and
refuses a chunk whose channel count differs from the configured one.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from myocollab.jit import kernel
from myocollab.runtime.clock import Clock

log = logging.getLogger("myocollab.runtime")

_F64 = np.dtype(np.float64)
#: ``tuple.__new__``: builds a named tuple below from its field values in one C call (its
#: generated ``__new__`` adds a Python-level call; these are built per stream in every cycle)
_tuple_new = tuple.__new__


class StreamLostError(RuntimeError):
    """The publisher of a stream is gone (its outlet closed or the connection broke)."""


class ChannelCountError(RuntimeError):
    """A stream delivered a chunk with another channel count than the configured one."""


class Chunk(NamedTuple):
    """Samples that arrived together (a named tuple: one is built per stream and cycle, and a
    tuple costs a fraction of a frozen dataclass).

    Attributes
    ----------
    samples : ndarray, shape (m, C)
        Values in the stream's unit (EMG mV, angles deg, force N).
    timestamps : ndarray, shape (m,), s
        Time stamps on the loop's clock (LSL local clock after clock-offset correction).
    """

    samples: np.ndarray
    timestamps: np.ndarray

    @property
    def n(self) -> int:
        return int(self.samples.shape[0])

    @staticmethod
    def empty(n_channels: int) -> Chunk:
        """A chunk of no samples (shared and read-only: one per channel count)."""
        got = _EMPTY.get(n_channels)
        if got is None:
            x, t = np.empty((0, n_channels)), np.empty(0)
            x.setflags(write=False)
            t.setflags(write=False)
            got = _EMPTY[n_channels] = Chunk(x, t)
        return got


_EMPTY: dict[int, Chunk] = {}


@runtime_checkable
class SampleSource(Protocol):
    """A non-blocking stream of multichannel samples."""

    #: Channel count the source was opened with.
    n_channels: int
    #: Human-readable name used in log lines.
    name: str

    def pull(self) -> Chunk:
        """Everything that arrived since the last call (possibly nothing).

        Raises
        ------
        StreamLostError
            When the publisher is gone.
        """
        ...

    def close(self) -> None:
        """Release the stream."""


class ArraySource:
    """Plays a pre-computed array as if it were arriving live, paced by a clock.

    Sample ``i`` becomes available once ``clock.now() >= t0_s + i / fs_hz``.

    Parameters
    ----------
    samples : ndarray, shape (n, C)
        The samples to deliver.
    fs_hz : float
        Sample rate, Hz.
    clock : Clock
        Clock deciding which samples have "arrived".
    t0_s : float
        Time of sample 0 on that clock, s.
    name : str
        Name used in log lines.
    loop : bool
        Start again from sample 0 after the end (timestamps keep increasing).
    """

    def __init__(
        self,
        samples: np.ndarray,
        fs_hz: float,
        clock: Clock,
        t0_s: float = 0.0,
        name: str = "array",
        loop: bool = False,
    ) -> None:
        arr = np.asarray(samples, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[0] == 0:
            raise ValueError(f"ArraySource '{name}': samples must have shape (n >= 1, C), got {arr.shape}")
        if not fs_hz > 0:
            raise ValueError(f"ArraySource '{name}': fs_hz must be > 0, got {fs_hz}")
        self.samples = arr
        self.fs_hz = float(fs_hz)
        self.clock = clock
        self.t0_s = float(t0_s)
        self.name = name
        self.loop = loop
        self.n_channels = int(arr.shape[1])
        self._next = 0
        self._empty = Chunk.empty(self.n_channels)

    def pull(self) -> Chunk:
        due = math.floor((self.clock.now() - self.t0_s) * self.fs_hz + 1e-9) + 1
        if not self.loop:
            due = min(due, self.samples.shape[0])
        if due <= self._next:
            return self._empty
        start, n = self._next, self.samples.shape[0]
        self._next = due
        if due - start == 1:  # one sample (1 ms cycles): the same float64 arithmetic without arange
            ts = np.array([self.t0_s + start / self.fs_hz])
        else:
            ts = self.t0_s + np.arange(start, due) / self.fs_hz
        if start // n == (due - 1) // n:  # no wrap-around inside the chunk: a view, no gather
            return _tuple_new(Chunk, (self.samples[start % n : (due - 1) % n + 1], ts))
        return Chunk(self.samples[np.arange(start, due) % n], ts)

    def close(self) -> None:
        pass


#: One step of a :class:`ScriptedSource`: a chunk, an exception to raise, or None (nothing).
ScriptStep = Chunk | BaseException | None


class ScriptedSource:
    """Delivers a fixed script of chunks, one entry per :meth:`pull` (fault-injection tests).

    Parameters
    ----------
    script : iterable of Chunk, exception or None
        Entry ``k`` is returned (or raised) by the ``k``-th pull; None means no data. After the
        end, pulls return nothing.
    n_channels : int
        Channel count the source claims.
    name : str
        Name used in log lines.
    """

    def __init__(self, script: Iterable[ScriptStep], n_channels: int, name: str = "scripted") -> None:
        self._script = list(script)
        self.n_channels = int(n_channels)
        self.name = name
        self._k = 0

    def pull(self) -> Chunk:
        step = self._script[self._k] if self._k < len(self._script) else None
        self._k += 1
        if isinstance(step, BaseException):
            raise step
        if step is None:
            return Chunk.empty(self.n_channels)
        return step

    def close(self) -> None:
        pass


class CallbackSource:
    """Calls ``fn()`` on each pull (tests that generate data from the loop's state)."""

    def __init__(self, fn: Callable[[], Chunk], n_channels: int, name: str = "callback") -> None:
        self._fn = fn
        self.n_channels = int(n_channels)
        self.name = name

    def pull(self) -> Chunk:
        return self._fn()

    def close(self) -> None:
        pass


class GuardResult(NamedTuple):
    """What :meth:`InputGuard.check` kept of a chunk (a named tuple: built for every stream in
    every cycle, it costs a fraction of a frozen dataclass).

    Attributes
    ----------
    samples : ndarray, shape (k, C)
        Accepted samples (finite, strictly increasing timestamps).
    timestamps : ndarray, shape (k,), s
    n_received : int
        Rows in the raw chunk.
    n_nonfinite : int
        Rows dropped because a value was NaN or inf.
    n_out_of_order : int
        Rows dropped because their timestamp was not after the newest accepted one.
    """

    samples: np.ndarray
    timestamps: np.ndarray
    n_received: int
    n_nonfinite: int
    n_out_of_order: int

    @property
    def fresh(self) -> bool:
        """At least one new sample was accepted."""
        return self.samples.shape[0] > 0


class InputGuard:
    """Per-stream validation with state (the newest accepted timestamp).

    Parameters
    ----------
    name : str
        Stream name for log lines.
    n_channels : int
        Expected channel count.
    log_every : int
        After the first occurrence, a dropped-sample kind is logged again only every
        ``log_every`` occurrences (one clear line, not a flood).
    """

    def __init__(self, name: str, n_channels: int, log_every: int = 200) -> None:
        self.name = name
        self.n_channels = int(n_channels)
        self.log_every = int(log_every)
        self._vet: Any = _chunk_in_order  # compiled on first use; warm_up() binds the compiled one
        self.reset()

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the vetting kernel now, not in the first cycle.

        numba loads a kernel's machine code for the argument types of its first call, so the
        kernel is called here once with the types a pull delivers (float64, C order; ~3 ms
        from the cache, which would otherwise land in the run's first cycle)."""
        self._vet = _chunk_in_order.compiled()
        self._vet(np.zeros((1, self.n_channels)), np.zeros(1), -math.inf)

    def reset(self) -> None:
        self.last_t_s = -np.inf
        self.total_nonfinite = 0
        self.total_out_of_order = 0
        self._events_nonfinite = 0
        self._events_order = 0

    def check(self, chunk: Chunk) -> GuardResult:
        """Vet ``chunk``.

        Raises
        ------
        ChannelCountError
            When the chunk's width differs from :attr:`n_channels`.
        """
        x, ts = chunk.samples, chunk.timestamps
        if type(x) is not np.ndarray or x.dtype != _F64:
            x = np.asarray(x, dtype=np.float64)
        if type(ts) is not np.ndarray or ts.dtype != _F64 or ts.ndim != 1:
            ts = np.asarray(ts, dtype=np.float64).reshape(-1)
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            width = x.shape[1] if x.ndim == 2 else x.shape
            raise ChannelCountError(
                f"stream '{self.name}' changed its channel count: expected {self.n_channels}, got {width}"
            )
        if ts.shape[0] != x.shape[0]:
            raise ChannelCountError(
                f"stream '{self.name}' delivered {x.shape[0]} samples with {ts.shape[0]} timestamps"
            )
        m = x.shape[0]
        if m == 0:
            return _tuple_new(GuardResult, (x, ts, 0, 0, 0))
        # fast path (one compiled pass): every value finite, timestamps finite, strictly
        # increasing and after the newest accepted sample
        if self._vet(x, ts, self.last_t_s):
            self.last_t_s = float(ts[-1])
            return _tuple_new(GuardResult, (x, ts, m, 0, 0))
        finite = np.all(np.isfinite(x), axis=1) & np.isfinite(ts)
        # Timestamps must exceed the running maximum (of earlier chunks and earlier rows).
        prev_max = np.maximum.accumulate(np.concatenate(([self.last_t_s], ts[:-1])))
        in_order = ts > prev_max
        keep = finite & in_order
        n_nonfinite = int(np.count_nonzero(~finite))
        n_order = int(np.count_nonzero(finite & ~in_order))
        if np.any(np.isfinite(ts)):
            self.last_t_s = max(self.last_t_s, float(np.max(ts[np.isfinite(ts)])))
        if n_nonfinite:
            self.total_nonfinite += n_nonfinite
            self._events_nonfinite += 1
            if self._events_nonfinite % self.log_every == 1 or self.log_every == 1:
                log.warning(
                    "stream '%s': dropped %d sample(s) holding NaN/inf (%d so far)",
                    self.name,
                    n_nonfinite,
                    self.total_nonfinite,
                )
        if n_order:
            self.total_out_of_order += n_order
            self._events_order += 1
            if self._events_order % self.log_every == 1 or self.log_every == 1:
                log.warning(
                    "stream '%s': dropped %d sample(s) with repeated or out-of-order timestamps (%d so far)",
                    self.name,
                    n_order,
                    self.total_out_of_order,
                )
        return GuardResult(x[keep], ts[keep], m, n_nonfinite, n_order)


@kernel
def _chunk_in_order(x: np.ndarray, ts: np.ndarray, last_t_s: float) -> bool:  # pragma: no cover - numba
    """True when every value of ``x`` (m, C) is finite and the timestamps ``ts`` (m,) are finite,
    strictly increasing and all after ``last_t_s`` (the guard's fast path; m >= 1)."""
    prev = last_t_s
    for i in range(ts.shape[0]):
        t = ts[i]
        if not t > prev:  # also NaN
            return False
        prev = t
        for k in range(x.shape[1]):
            if not np.isfinite(x[i, k]):
                return False
    return bool(np.isfinite(prev))


class SampleHold:
    """Aligns a slower or jittered stream (angles) to EMG timestamps by sample-and-hold.

    Each EMG sample at time ``t`` gets the newest held sample with timestamp ``<= t``; when none
    is that old yet, the oldest known is used. At most ``max_keep`` samples are kept (bounded
    memory also when nothing is aligned, e.g. with a force stream instead of a model).

    The held samples live in preallocated buffers; :meth:`push` and :meth:`align` are one
    compiled call each (no per-cycle allocation but the aligned output).
    """

    def __init__(self, n_channels: int, max_keep: int = 4096) -> None:
        self.n_channels = int(n_channels)
        self.max_keep = int(max_keep)
        if self.max_keep < 1:
            raise ValueError(f"SampleHold.max_keep must be >= 1, got {max_keep}")
        self._tb = np.empty(self.max_keep)
        self._xb = np.empty((self.max_keep, self.n_channels))
        self._push: Any = _hold_push  # compiled on first use; warm_up() binds the compiled ones
        self._align: Any = _hold_align
        self.reset()

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the kernels now, not in the first cycle.

        As :meth:`InputGuard.warm_up`: each kernel is called once with the argument types of
        the cycle's calls, on scratch buffers (the held samples are not touched)."""
        self._push = _hold_push.compiled()
        self._align = _hold_align.compiled()
        tb, xb = np.empty(2), np.empty((2, self.n_channels))
        n = self._push(tb, xb, 0, np.zeros(1), np.zeros((1, self.n_channels)))
        self._align(tb, xb, n, np.zeros(1), np.empty((1, self.n_channels)))

    def reset(self) -> None:
        self._n = 0

    @property
    def _t(self) -> np.ndarray:
        """Held timestamps, oldest first (a view)."""
        return self._tb[: self._n]

    @property
    def _x(self) -> np.ndarray:
        """Held samples, shape (n, C) (a view)."""
        return self._xb[: self._n]

    @property
    def started(self) -> bool:
        return self._n > 0

    @property
    def newest_t(self) -> float:
        """Timestamp of the newest held sample, s (-inf before any): EMG rows stamped at or
        before it have their final aligned value (later samples are all newer)."""
        return float(self._tb[self._n - 1]) if self._n else -math.inf

    def push(self, result: GuardResult) -> None:
        """Add accepted samples (timestamps increasing across calls, as the guard ensures)."""
        if not result.fresh:
            return
        x, t = result.samples, result.timestamps
        if x.dtype != _F64 or x.ndim != 2:
            x = np.asarray(x, dtype=np.float64).reshape(-1, self.n_channels)
        if type(t) is not np.ndarray or t.dtype != _F64:
            t = np.asarray(t, dtype=np.float64)
        self._n = self._push(self._tb, self._xb, self._n, t, x)

    def align(self, t_s: np.ndarray) -> np.ndarray:
        """Held values at times ``t_s`` (m,), shape (m, n_channels); drop history no longer needed."""
        if not self.started:
            raise RuntimeError("SampleHold.align called before any sample arrived")
        t = t_s
        if type(t) is not np.ndarray or t.dtype != _F64 or t.ndim != 1:
            t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        out = np.empty((t.shape[0], self.n_channels))
        self._n = self._align(self._tb, self._xb, self._n, t, out)
        return out


@kernel
def _hold_push(tb: np.ndarray, xb: np.ndarray, n: int, ts: np.ndarray, x: np.ndarray) -> int:  # pragma: no cover
    """Append rows ``(ts, x)`` to the first ``n`` rows of the buffers ``tb`` (K,), ``xb`` (K, C),
    keeping the newest ``K``; returns the new count."""
    cap = tb.shape[0]
    m = ts.shape[0]
    first = m - cap if m > cap else 0  # rows of the chunk that are kept
    keep_old = cap - (m - first)  # room left for old rows
    if n > keep_old:  # drop the oldest held rows
        drop = n - keep_old
        for i in range(keep_old):
            tb[i] = tb[i + drop]
            for k in range(xb.shape[1]):
                xb[i, k] = xb[i + drop, k]
        n = keep_old
    for i in range(first, m):
        tb[n] = ts[i]
        for k in range(xb.shape[1]):
            xb[n, k] = x[i, k]
        n += 1
    return n


@kernel
def _hold_align(tb: np.ndarray, xb: np.ndarray, n: int, t_s: np.ndarray, out: np.ndarray) -> int:  # pragma: no cover
    """``out[i]`` = the held row with the newest timestamp ``<= t_s[i]`` (the oldest when none),
    i.e. ``xb[max(searchsorted(tb[:n], t_s, "right") - 1, 0)]``; ``t_s`` increasing. Drops the
    rows older than the newest one used; returns the new count."""
    m = t_s.shape[0]
    j = 0  # candidate index, nondecreasing while t_s increases
    j_max = 0
    for i in range(m):
        t = t_s[i]
        if i > 0 and not t >= t_s[i - 1]:  # out of order (the guard prevents it): search afresh
            j = 0
        while j + 1 < n and tb[j + 1] <= t:
            j += 1
        if j > j_max:
            j_max = j
        for k in range(xb.shape[1]):
            out[i, k] = xb[j, k]
    j = j_max
    if m == 0 or j == 0:
        return n
    for i in range(n - j):
        tb[i] = tb[i + j]
        for k in range(xb.shape[1]):
            xb[i, k] = xb[i + j, k]
    return n - j

"""Lab Streaming Layer inlets and outlets for the online loop (pylsl).

* :func:`resolve_stream` finds a stream by name (or type) within a bounded timeout and raises
  :class:`StreamNotFoundError` with a message saying what was looked for and what is visible.
* :class:`LSLSource` is a :class:`~myocollab.runtime.sources.SampleSource` over an inlet: it
  pulls without blocking, converts the sender's time stamps to this machine's LSL clock with
  ``time_correction`` (refreshed periodically) and raises
  :class:`~myocollab.runtime.sources.StreamLostError` when the publisher is gone.
* :class:`LSLSink` publishes one vector per cycle (the force estimate, the commanded velocity).

All of it stays on loopback when ``LSLAPICFG`` points at the repository's ``lsl_api.cfg``
(``ResolveScope = machine``); :func:`ensure_loopback_config` sets that default.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np

from myocollab.runtime.sources import Chunk, StreamLostError

log = logging.getLogger("myocollab.runtime")


class StreamNotFoundError(LookupError):
    """No LSL stream matched within the resolve timeout."""


def ensure_loopback_config() -> str | None:
    """Point ``LSLAPICFG`` at the repository's ``lsl_api.cfg`` unless it is already set.

    Must run before pylsl is first imported (liblsl reads the file once). Returns the value in
    force (None when neither is available).
    """
    if "LSLAPICFG" not in os.environ:
        for parent in Path(__file__).resolve().parents:
            cand = parent / "lsl_api.cfg"
            if cand.is_file():
                os.environ["LSLAPICFG"] = str(cand)
                break
    return os.environ.get("LSLAPICFG")


ensure_loopback_config()
import pylsl  # noqa: E402  (after LSLAPICFG is set)
from pylsl.util import LostError  # noqa: E402


def visible_streams(timeout_s: float = 0.5) -> list[tuple[str, str, int, float]]:
    """``(name, type, channels, nominal rate)`` of the streams visible now."""
    return [
        (i.name(), i.type(), i.channel_count(), i.nominal_srate()) for i in pylsl.resolve_streams(wait_time=timeout_s)
    ]


def resolve_stream(name: str = "", type: str = "", timeout_s: float = 5.0) -> pylsl.StreamInfo:
    """Find one stream by ``name`` (preferred) or by content ``type``.

    Raises
    ------
    StreamNotFoundError
        When nothing matched within ``timeout_s``; the message lists the streams that are visible.
    ValueError
        When neither name nor type is given, or the timeout is not positive.
    """
    if not name and not type:
        raise ValueError("resolve_stream needs a stream name or type")
    if not timeout_s > 0:
        raise ValueError(f"resolve timeout must be > 0 s, got {timeout_s}")
    prop, value = ("name", name) if name else ("type", type)
    infos = pylsl.resolve_byprop(prop, value, 1, float(timeout_s))
    if not infos:
        others = visible_streams(0.2)
        seen = ", ".join(f"'{n}' (type {t}, {c} ch)" for n, t, c, _ in others) or "none"
        raise StreamNotFoundError(
            f"no LSL stream with {prop} '{value}' found within {timeout_s:g} s (visible: {seen}). "
            f"Is the publisher running (e.g. `myocollab stream simulate`)? LSLAPICFG={os.environ.get('LSLAPICFG')}"
        )
    if len(infos) > 1:
        log.warning("%d streams with %s '%s'; using the first (source_id %s)", len(infos), prop, value, infos[0].source_id())
    return infos[0]


class LSLSource:
    """A non-blocking :class:`~myocollab.runtime.sources.SampleSource` over an LSL inlet.

    Parameters
    ----------
    info : pylsl.StreamInfo
        A resolved stream (:func:`resolve_stream`).
    n_channels : int
        Expected channel count; a stream with another count is refused at open.
    max_buflen_s : float
        Inlet buffer, s of data (older samples are dropped by liblsl when the loop stalls).
    open_timeout_s : float
        Bound on opening the stream and on the first clock-offset measurement, s.
    time_correction_every_s : float
        Refresh period of the clock offset, s (measured on ``time.monotonic``).
    max_chunk : int
        Most samples taken per pull; the rest is taken by the next pulls.
    """

    def __init__(
        self,
        info: pylsl.StreamInfo,
        n_channels: int,
        max_buflen_s: float = 10.0,
        open_timeout_s: float = 5.0,
        time_correction_every_s: float = 5.0,
        max_chunk: int = 65536,
    ) -> None:
        self.name = info.name()
        got = info.channel_count()
        if got != n_channels:
            raise ValueError(
                f"LSL stream '{self.name}' has {got} channels, the configuration expects {n_channels}"
            )
        self.n_channels = int(n_channels)
        self.nominal_srate_hz = float(info.nominal_srate())
        self._inlet = pylsl.StreamInlet(
            info, max_buflen=max(1, int(np.ceil(max_buflen_s))), recover=False, as_numpy=True
        )
        try:
            self._inlet.open_stream(timeout=float(open_timeout_s))
            self.offset_s = float(self._inlet.time_correction(timeout=float(open_timeout_s)))
        except pylsl.util.TimeoutError as exc:
            self._inlet.close_stream()
            raise StreamNotFoundError(f"LSL stream '{self.name}' did not open within {open_timeout_s:g} s") from exc
        self._tc_every_s = float(time_correction_every_s)
        self._tc_last = time.monotonic()
        self.max_chunk = int(max_chunk)
        self.closed = False

    def _refresh_offset(self) -> None:
        now = time.monotonic()
        if now - self._tc_last < self._tc_every_s:
            return
        self._tc_last = now
        try:
            self.offset_s = float(self._inlet.time_correction(timeout=0.0))
        except pylsl.util.TimeoutError:
            pass  # keep the previous estimate; liblsl refreshes in the background

    def pull(self) -> Chunk:
        if self.closed:
            raise StreamLostError(f"LSL stream '{self.name}' is closed")
        try:
            samples, ts = self._inlet.pull_chunk(timeout=0.0, max_samples=self.max_chunk)
            self._refresh_offset()
        except LostError as exc:
            raise StreamLostError(f"LSL stream '{self.name}': {exc}") from exc
        x = np.asarray(samples, dtype=np.float64)
        t = np.asarray(ts, dtype=np.float64)
        if t.shape[0] == 0:
            return Chunk.empty(self.n_channels)
        return Chunk(x.reshape(t.shape[0], -1), t + self.offset_s)

    def discard_backlog(self) -> int:
        """Drop everything buffered so far (called when a run starts); returns the sample count."""
        n = 0
        while True:
            try:
                _, ts = self._inlet.pull_chunk(timeout=0.0, max_samples=self.max_chunk)
            except LostError as exc:
                raise StreamLostError(f"LSL stream '{self.name}': {exc}") from exc
            n += len(ts)
            if len(ts) < self.max_chunk:
                return n

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._inlet.close_stream()


def open_source(
    name: str, type: str, n_channels: int, resolve_timeout_s: float = 5.0, time_correction_every_s: float = 5.0
) -> LSLSource:
    """:func:`resolve_stream` then :class:`LSLSource` (both bounded by ``resolve_timeout_s``)."""
    info = resolve_stream(name, type, resolve_timeout_s)
    return LSLSource(
        info, n_channels, open_timeout_s=resolve_timeout_s, time_correction_every_s=time_correction_every_s
    )


def make_outlet(
    name: str,
    type: str,
    channel_names: tuple[str, ...],
    unit: str,
    srate_hz: float,
    source_id: str = "",
    chunk_size: int = 0,
) -> pylsl.StreamOutlet:
    """A float32 outlet whose description names the channels and their unit."""
    info = pylsl.StreamInfo(name, type, len(channel_names), srate_hz, "float32", source_id or f"myocollab-{name}")
    chans = info.desc().append_child("channels")
    for ch in channel_names:
        c = chans.append_child("channel")
        c.append_child_value("label", ch)
        c.append_child_value("unit", unit)
    info.desc().append_child_value("manufacturer", "myocollab")
    return pylsl.StreamOutlet(info, chunk_size)


class LSLSink:
    """Publishes one vector per cycle (``push``), e.g. the force estimate or the velocity command.

    Parameters
    ----------
    name, type : str
        Stream name and content type.
    channel_names : tuple of str
        One label per value.
    unit : str
        Unit of every channel (``"N"``, ``"m/s"``).
    srate_hz : float
        Nominal rate (1 / cycle), Hz.
    """

    def __init__(self, name: str, type: str, channel_names: tuple[str, ...], unit: str, srate_hz: float) -> None:
        self.name = name
        self.outlet = make_outlet(name, type, channel_names, unit, srate_hz)
        self._n = len(channel_names)

    def push(self, values: np.ndarray) -> None:
        v = np.asarray(values, dtype=np.float32).reshape(self._n)
        self.outlet.push_sample(v)

    def close(self) -> None:
        del self.outlet


def local_clock() -> float:
    """LSL's clock, s (the time base of all corrected time stamps)."""
    return float(pylsl.local_clock())

"""Session recording: everything the loop receives and sends, in one HDF5 file.

The file is opened in HDF5's single-writer/multiple-reader (SWMR) mode with every dataset
created up front, chunked and resizable; rows are buffered in memory and appended and flushed
every ``flush_every_cycles`` cycles. A writer that crashes or is killed leaves a file that
opens and holds every cycle up to the last flush (tested by killing a writer process).

Layout (``format = "myocollab-runtime-session"``, ``format_version = 1``)::

    /                          attrs: format, format_version, config_json, streams_json,
                               cycle_s, created_utc, myocollab_version
    /status                    (1,) int8: 0 while running, 1 after a clean close
    /streams/<key>/samples     (N, C) float64  raw rows as received (incl. NaN, out of order)
    /streams/<key>/timestamps  (N,)   float64  s, loop clock
    /streams/<key>/cycle       (N,)   int64    cycle in which the row arrived
    /cycles/<field>            one row per cycle, fields of ``loop.CycleRecord``

``<key>`` is ``emg``, ``angles`` and, with a force stream, ``force``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from myocollab.data.recording import Recording
from myocollab.runtime.loop import STAGES, CycleResult

FORMAT = "myocollab-runtime-session"
FORMAT_VERSION = 1

#: Per-cycle vector fields and their widths.
_VEC_FIELDS: dict[str, int] = {
    "t_stage_s": len(STAGES),
    "force_n": 3,
    "dforce_n": 3,
    "v_request_m_s": 3,
    "v_command_m_s": 3,
    "robot_position_m": 3,
    "robot_contact_n": 3,
}
#: Per-cycle integer vector fields and their widths.
_INT_VEC_FIELDS: dict[str, int] = {"submotion": 3}
#: Per-cycle scalar fields and their dtypes.
_SCALAR_FIELDS: dict[str, Any] = {
    "cycle": np.int64,
    "t_sched_s": np.float64,
    "late_streak": np.int64,
    "operator_stop": np.int8,
    "flags": np.int64,
    "robot_t_s": np.float64,
}
_PER_STREAM: tuple[str, ...] = ("n_received", "n_accepted", "input_event", "bad_width")


def is_session_file(path: str | Path) -> bool:
    """True when ``path`` is an HDF5 file written by :class:`SessionRecorder`."""
    try:
        with h5py.File(path, "r", swmr=True) as f:
            return f.attrs.get("format") == FORMAT
    except (OSError, ValueError):
        return False


class SessionRecorder:
    """Appends every :class:`~myocollab.runtime.loop.CycleResult` to an HDF5 session file.

    Parameters
    ----------
    path : str or Path
        Output file (its folder is created). An existing file is refused.
    streams : dict of str -> int
        Channel count per stream key (``{"emg": 6, "angles": 4}``).
    config_json : str
        The run's configuration, stored verbatim (replay rebuilds the pipeline from it).
    cycle_s : float
        Control cycle, s.
    flush_every_cycles : int
        Append buffered rows and flush the file every this many cycles.
    stream_names : dict of str -> str, optional
        Source names (LSL stream names) per key, stored for reference.
    """

    def __init__(
        self,
        path: str | Path,
        streams: dict[str, int],
        config_json: str,
        cycle_s: float,
        flush_every_cycles: int = 20,
        stream_names: dict[str, str] | None = None,
    ) -> None:
        if flush_every_cycles < 1:
            raise ValueError(f"flush_every_cycles must be >= 1, got {flush_every_cycles}")
        if "emg" not in streams:
            raise ValueError("SessionRecorder needs an 'emg' stream")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"session file already exists: {self.path}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.streams = dict(streams)
        self.flush_every_cycles = int(flush_every_cycles)
        from myocollab import __version__

        f = h5py.File(self.path, "w", libver="latest")
        self._f = f
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["config_json"] = config_json
        f.attrs["cycle_s"] = float(cycle_s)
        f.attrs["streams_json"] = json.dumps(
            {k: {"n_channels": int(c), "name": (stream_names or {}).get(k, k)} for k, c in self.streams.items()}
        )
        f.attrs["created_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        f.attrs["myocollab_version"] = __version__
        f.create_dataset("status", data=np.zeros(1, dtype=np.int8))
        self._ds: dict[str, h5py.Dataset] = {}
        for key, c in self.streams.items():
            g = f.create_group(f"streams/{key}")
            self._ds[f"s/{key}/samples"] = g.create_dataset(
                "samples", shape=(0, c), maxshape=(None, c), dtype=np.float64, chunks=(1024, c)
            )
            self._ds[f"s/{key}/timestamps"] = g.create_dataset(
                "timestamps", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(4096,)
            )
            self._ds[f"s/{key}/cycle"] = g.create_dataset(
                "cycle", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(4096,)
            )
        cg = f.create_group("cycles")
        for name, width in _VEC_FIELDS.items():
            self._ds[f"c/{name}"] = cg.create_dataset(
                name, shape=(0, width), maxshape=(None, width), dtype=np.float64, chunks=(256, width)
            )
        for name, width in _INT_VEC_FIELDS.items():
            self._ds[f"c/{name}"] = cg.create_dataset(
                name, shape=(0, width), maxshape=(None, width), dtype=np.int64, chunks=(256, width)
            )
        for name, dtype in _SCALAR_FIELDS.items():
            self._ds[f"c/{name}"] = cg.create_dataset(
                name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(1024,)
            )
        for key in self.streams:
            for name in _PER_STREAM:
                self._ds[f"c/{name}_{key}"] = cg.create_dataset(
                    f"{name}_{key}", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(1024,)
                )
        f.swmr_mode = True
        self._buf: dict[str, list[np.ndarray]] = {k: [] for k in self._ds}
        self._pending = 0
        self.n_cycles = 0
        self.closed = False

    def append(self, result: CycleResult) -> None:
        """Buffer one cycle; flush when ``flush_every_cycles`` are pending."""
        if self.closed:
            raise RuntimeError(f"session file {self.path} is closed")
        rec = result.record
        b = self._buf
        for key in self.streams:
            chunk = result.raw.get(key)
            if chunk is not None and chunk.n:
                x = np.asarray(chunk.samples, dtype=np.float64)
                b[f"s/{key}/samples"].append(x)
                b[f"s/{key}/timestamps"].append(np.asarray(chunk.timestamps, dtype=np.float64))
                b[f"s/{key}/cycle"].append(np.full(x.shape[0], rec.cycle, dtype=np.int64))
            b[f"c/n_received_{key}"].append(np.array([rec.n_received.get(key, 0)]))
            b[f"c/n_accepted_{key}"].append(np.array([rec.n_accepted.get(key, 0)]))
            b[f"c/input_event_{key}"].append(np.array([rec.input_event.get(key, 0)]))
            b[f"c/bad_width_{key}"].append(np.array([rec.bad_width.get(key, 0)]))
        for name in _VEC_FIELDS:
            b[f"c/{name}"].append(np.asarray(getattr(rec, name), dtype=np.float64).reshape(1, -1))
        for name in _INT_VEC_FIELDS:
            b[f"c/{name}"].append(np.asarray(getattr(rec, name), dtype=np.int64).reshape(1, -1))
        for name in _SCALAR_FIELDS:
            b[f"c/{name}"].append(np.array([getattr(rec, name)]))
        self._pending += 1
        self.n_cycles += 1
        if self._pending >= self.flush_every_cycles:
            self.flush()

    def flush(self) -> None:
        """Append all buffered rows to the file and flush it to disk."""
        if self.closed:
            return
        for key, parts in self._buf.items():
            if not parts:
                continue
            ds = self._ds[key]
            block = np.concatenate(parts, axis=0).astype(ds.dtype, copy=False)
            n0 = ds.shape[0]
            ds.resize(n0 + block.shape[0], axis=0)
            ds[n0:] = block
            parts.clear()
        self._f.flush()
        self._pending = 0

    def close(self) -> None:
        """Flush, mark the file complete and close it (idempotent)."""
        if self.closed:
            return
        self.flush()
        self._ds_status = self._f["status"]
        self._ds_status[0] = 1
        self._f.flush()
        self._f.close()
        self.closed = True

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class StreamLog:
    """One recorded input stream: raw rows and the cycle each arrived in."""

    samples: np.ndarray
    timestamps: np.ndarray
    cycle: np.ndarray
    name: str

    @property
    def n_channels(self) -> int:
        return int(self.samples.shape[1])


@dataclass(frozen=True)
class SessionLog:
    """A session file read back (:func:`read_session`).

    Attributes
    ----------
    path : Path
    config : dict
        The run's configuration (``RuntimeConfig.to_dict()``).
    cycle_s : float
    streams : dict of str -> StreamLog
    cycles : dict of str -> ndarray
        Per-cycle fields (same names as ``CycleRecord`` plus ``<field>_<stream>`` counters).
    complete : bool
        The writer closed the file cleanly.
    attrs : dict
        Root attributes.
    """

    path: Path
    config: dict[str, Any]
    cycle_s: float
    streams: dict[str, StreamLog]
    cycles: dict[str, np.ndarray]
    complete: bool
    attrs: dict[str, Any]

    @property
    def n_cycles(self) -> int:
        """Cycles whose every field was flushed."""
        return int(min(len(v) for v in self.cycles.values())) if self.cycles else 0

    def to_recording(self, fs_hz: float | None = None) -> Recording:
        """The EMG (with angles held onto its timestamps, and force if streamed) as a :class:`Recording`.

        Rows with non-finite values or timestamps not after the previous kept one are left out,
        as the loop's guard did.
        """
        emg = self.streams["emg"]
        keep = _increasing_finite(emg.samples, emg.timestamps)
        t = emg.timestamps[keep]
        if t.shape[0] == 0:
            raise ValueError(f"{self.path}: the session holds no valid EMG sample")
        rate = float(fs_hz or self.config.get("emg_fs_hz") or 1.0 / np.median(np.diff(t)))
        extra: dict[str, np.ndarray | None] = {"angles": None, "force": None}
        for key in ("angles", "force"):
            s = self.streams.get(key)
            if s is None:
                continue
            k = _increasing_finite(s.samples, s.timestamps)
            if not np.any(k):
                continue
            st, sx = s.timestamps[k], s.samples[k]
            idx = np.clip(np.searchsorted(st, t, side="right") - 1, 0, st.shape[0] - 1)
            extra[key] = sx[idx]
        return Recording(
            t=t - t[0],
            emg=emg.samples[keep],
            fs_hz=rate,
            angles=extra["angles"],
            force=extra["force"],
            meta={
                "source": f"myocollab runtime session {self.path.name}",
                "session": str(self.attrs.get("created_utc", "")),
                "lsl_t0_s": float(t[0]),
            },
        )


def _increasing_finite(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    keep = np.zeros(t.shape[0], dtype=bool)
    last = -np.inf
    finite = np.all(np.isfinite(x), axis=1) & np.isfinite(t)
    for i in range(t.shape[0]):
        if finite[i] and t[i] > last:
            keep[i] = True
        if np.isfinite(t[i]):
            last = max(last, t[i])
    return keep


def read_session(path: str | Path) -> SessionLog:
    """Read a session file (also one whose writer crashed: everything up to the last flush).

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ValueError
        When ``path`` is not a runtime session file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"session file not found: {path}")
    try:
        f = h5py.File(path, "r", swmr=True)
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file ({exc})") from exc
    with f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a myocollab runtime session (attribute 'format' is {f.attrs.get('format')!r})")
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
        streams_meta = json.loads(str(attrs["streams_json"]))
        streams = {
            key: StreamLog(
                samples=f[f"streams/{key}/samples"][()],
                timestamps=f[f"streams/{key}/timestamps"][()],
                cycle=f[f"streams/{key}/cycle"][()],
                name=str(meta.get("name", key)),
            )
            for key, meta in streams_meta.items()
        }
        cycles = {name: ds[()] for name, ds in f["cycles"].items()}
        complete = bool(f["status"][0] == 1)
    n = min((len(v) for v in cycles.values()), default=0)
    cycles = {k: v[:n] for k, v in cycles.items()}
    # rows of a stream that arrived after the last complete cycle are not part of the log
    trimmed = {}
    for k, s in streams.items():
        m = min(s.samples.shape[0], s.timestamps.shape[0], s.cycle.shape[0])
        m = min(m, int(np.searchsorted(s.cycle[:m], n, side="left")))
        trimmed[k] = StreamLog(s.samples[:m], s.timestamps[:m], s.cycle[:m], s.name)
    streams = trimmed
    return SessionLog(
        path=path,
        config=json.loads(str(attrs["config_json"])),
        cycle_s=float(attrs["cycle_s"]),
        streams=streams,
        cycles=cycles,
        complete=complete,
        attrs=attrs,
    )

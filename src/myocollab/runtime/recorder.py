"""Session recording: everything the loop receives and sends, in one HDF5 file.

The file is opened in HDF5's single-writer/multiple-reader (SWMR) mode with every dataset
created up front, chunked and resizable; rows are buffered in memory and appended and flushed
every ``flush_every_cycles`` cycles. A writer that crashes or is killed leaves a file that
opens and holds every cycle up to the last flush (tested by killing a writer process).

Layout (``format = "myocollab-runtime-session"``, ``format_version = 1``)::

    /                          attrs: format, format_version, config_json, streams_json,
                               cycle_s, created_utc, myocollab_version
    /status                (1,) int8: 0 while running, 1 after a clean close
    /streams/<key>/table   (N, 2 + C) float64: timestamp (s, loop clock), cycle in which the
                           row arrived, then the C raw values as received (incl. NaN, out of order)
    /cycles/table          (n, W) float64: one row per cycle, the fields of ``loop.CycleRecord``
                           side by side; attribute ``columns_json`` lists
                           [name, first column, width, is_integer]

Few, wide datasets keep a flush cheap (each dataset costs a resize and a write in SWMR mode).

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

#: Per-cycle fields: (name, width, integer?). Stored side by side in one float64 table
#: (integers are exact in float64 up to 2**53), so that a flush touches few datasets.
_CYCLE_FIELDS: tuple[tuple[str, int, bool], ...] = (
    ("cycle", 1, True),
    ("t_sched_s", 1, False),
    ("t_stage_s", len(STAGES), False),
    ("late_streak", 1, True),
    ("operator_stop", 1, True),
    ("flags", 1, True),
    ("force_n", 3, False),
    ("dforce_n", 3, False),
    ("submotion", 3, True),
    ("v_request_m_s", 3, False),
    ("v_command_m_s", 3, False),
    ("robot_t_s", 1, False),
    ("robot_position_m", 3, False),
    ("robot_contact_n", 3, False),
)
#: Per-cycle, per-stream counters (``<name>_<stream>``, integers).
_PER_STREAM: tuple[str, ...] = ("n_received", "n_accepted", "input_event", "bad_width")


def _columns(streams: list[str]) -> list[tuple[str, int, int, bool]]:
    """(name, start column, width, integer?) of the cycle table."""
    out, start = [], 0
    fields = list(_CYCLE_FIELDS) + [(f"{n}_{k}", 1, True) for k in streams for n in _PER_STREAM]
    for name, width, is_int in fields:
        out.append((name, start, width, is_int))
        start += width
    return out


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
    rig_json : str, optional
        The run's :class:`~myocollab.rig.Rig` as JSON, stored in the ``rig_json`` attribute
        (``myocollab.runtime.session.session_rig`` reads it back).
    """

    def __init__(
        self,
        path: str | Path,
        streams: dict[str, int],
        config_json: str,
        cycle_s: float,
        flush_every_cycles: int = 20,
        stream_names: dict[str, str] | None = None,
        rig_json: str | None = None,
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
        if rig_json is not None:
            f.attrs["rig_json"] = rig_json
        f.attrs["streams_json"] = json.dumps(
            {k: {"n_channels": int(c), "name": (stream_names or {}).get(k, k)} for k, c in self.streams.items()}
        )
        f.attrs["created_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        f.attrs["myocollab_version"] = __version__
        f.create_dataset("status", data=np.zeros(1, dtype=np.int8))
        self._ds: dict[str, h5py.Dataset] = {}
        for key, c in self.streams.items():
            g = f.create_group(f"streams/{key}")
            # columns: timestamp, cycle, then the C channels
            ds = g.create_dataset("table", shape=(0, c + 2), maxshape=(None, c + 2), dtype=np.float64, chunks=(2048, c + 2))
            ds.attrs["columns"] = json.dumps(["timestamp_s", "cycle"] + [f"ch{i}" for i in range(c)])
            self._ds[f"s/{key}"] = ds
        self._columns = _columns(list(self.streams))
        width = sum(w for _, _, w, _ in self._columns)
        ds = f.create_group("cycles").create_dataset(
            "table", shape=(0, width), maxshape=(None, width), dtype=np.float64, chunks=(512, width)
        )
        ds.attrs["columns_json"] = json.dumps(self._columns)
        self._ds["cycles"] = ds
        self._width = width
        f.swmr_mode = True
        self._buf: dict[str, list[np.ndarray]] = {k: [] for k in self._ds}
        self._scalar_from_dicts = {f"{n}_{k}": (n, k) for k in self.streams for n in _PER_STREAM}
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
                rows = np.empty((x.shape[0], x.shape[1] + 2))
                rows[:, 0] = chunk.timestamps
                rows[:, 1] = rec.cycle
                rows[:, 2:] = x
                b[f"s/{key}"].append(rows)
        row = np.empty((1, self._width))
        for name, start, width, _ in self._columns:
            if name in self._scalar_from_dicts:
                field, key = self._scalar_from_dicts[name]
                row[0, start] = getattr(rec, field).get(key, 0)
            else:
                row[0, start : start + width] = np.asarray(getattr(rec, name), dtype=np.float64).reshape(-1)
        b["cycles"].append(row)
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
        tables = {key: f[f"streams/{key}/table"][()] for key in streams_meta}
        table = f["cycles/table"][()]
        columns = json.loads(str(f["cycles/table"].attrs["columns_json"]))
        complete = bool(f["status"][0] == 1)
    n = int(table.shape[0])
    cycles: dict[str, np.ndarray] = {}
    for name, start, width, is_int in columns:
        col = table[:, start : start + width]
        col = col[:, 0] if width == 1 and name not in ("submotion",) else col
        cycles[name] = col.astype(np.int64) if is_int else col
    streams: dict[str, StreamLog] = {}
    for key, meta in streams_meta.items():
        tab = tables[key]
        m = int(np.searchsorted(tab[:, 1], n, side="left"))  # rows of cycles that were flushed
        streams[key] = StreamLog(
            samples=tab[:m, 2:], timestamps=tab[:m, 0], cycle=tab[:m, 1].astype(np.int64), name=str(meta.get("name", key))
        )
    return SessionLog(
        path=path,
        config=json.loads(str(attrs["config_json"])),
        cycle_s=float(attrs["cycle_s"]),
        streams=streams,
        cycles=cycles,
        complete=complete,
        attrs=attrs,
    )

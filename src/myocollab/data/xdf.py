"""XDF (Lab Streaming Layer) import, and a minimal XDF writer.

:func:`read_xdf` loads a file with ``pyxdf`` (clock synchronisation and time-stamp dejittering
on), picks the EMG stream and optionally an angle stream and a force stream, and aligns them
onto the EMG clock with :func:`myocollab.data.align.align_to_clock` (interpolated when the other
stream is slower, anti-aliased when it is faster). The recording covers the time span all chosen
streams share; ``t`` starts at 0 and the LSL time of the first kept EMG sample is kept in
``meta["xdf_t0_s"]``.

Time stamps are dejittered per segment (pyxdf); a segment break (by default a step over 1 s or
500 samples) stays a visible gap, which the validation reports as an error. Shorter runs of dropped
samples are spread over the linear fit by dejittering; they show up as a warning that the rate of
the time stamps differs from the nominal rate (``ValidationConfig.rate_mismatch_tol``). A tighter
break threshold would turn jittery (chunk-stamped) streams into false gaps, so it is an option.

Stream selection (case-insensitive): a role is filled by the stream whose ``type`` is one of
``EMG`` / ``Angles, Angle, MoCap, Kinematics, Goniometer`` / ``Force, Forces, Wrench, FT``, or,
failing that, whose ``name`` contains ``emg`` / ``angle`` / ``force``. Pass ``emg=``,
``angles=``, ``force=`` with a stream name to choose explicitly. Two candidates for one role
is an error listing them.

Units: channel ``unit`` entries ``V``, ``mV``, ``uV``/``µV``/``microvolts`` are scaled to mV;
``rad`` angles to degrees; force must be ``N`` (or unlabelled, assumed N). A missing EMG unit
is assumed mV and reported in the warnings.

:func:`write_xdf` writes numeric streams (``double64``) with explicit time stamps, one clock
offset pair per stream and a footer. It exists so tests and tools can produce XDF without
LabRecorder; it is not a replacement for it.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from myocollab.data._atomic import atomic_path
from myocollab.data.align import align_to_clock, overlap
from myocollab.data.recording import Recording
from myocollab.data.validate import (
    DEFAULT_VALIDATION,
    RecordingError,
    ValidationConfig,
    check_finite,
    validate_recording,
    with_warnings,
)

_TYPES = {
    "emg": {"emg"},
    "angles": {"angles", "angle", "mocap", "kinematics", "goniometer", "joint angles"},
    "force": {"force", "forces", "wrench", "ft"},
}
_NAME_HINT = {"emg": "emg", "angles": "angle", "force": "force"}
_EMG_SCALE_TO_MV = {"v": 1e3, "volts": 1e3, "mv": 1.0, "millivolts": 1.0, "uv": 1e-3, "µv": 1e-3, "μv": 1e-3,
                    "microvolts": 1e-3}


@dataclass
class XdfStream:
    """One stream to write with :func:`write_xdf`.

    Attributes
    ----------
    name, type : str
        LSL stream name and content type.
    time_stamps : ndarray, shape (n,), s
    time_series : ndarray, shape (n, k)
    nominal_srate : float
        Declared rate, Hz (0 for irregular).
    labels, units : sequence of str
        Per-channel label and unit (may be empty).
    """

    name: str
    type: str
    time_stamps: np.ndarray
    time_series: np.ndarray
    nominal_srate: float
    labels: Sequence[str] = ()
    units: Sequence[str] = ()
    source_id: str = field(default="")


def _first(info: dict[str, Any], key: str, default: str = "") -> str:
    v = info.get(key)
    if isinstance(v, list) and v:
        return str(v[0]) if v[0] is not None else default
    return default


def _channels(stream: dict[str, Any]) -> tuple[list[str], list[str]]:
    info = stream["info"]
    n = int(_first(info, "channel_count", "0") or 0)
    labels = [f"ch{i + 1}" for i in range(n)]
    units = [""] * n
    try:
        chans = info["desc"][0]["channels"][0]["channel"]
        for i, ch in enumerate(chans[:n]):
            labels[i] = _first(ch, "label", labels[i]) or labels[i]
            units[i] = _first(ch, "unit", "")
    except (KeyError, IndexError, TypeError):
        pass
    return labels, units


def _pick(streams: list[dict[str, Any]], role: str, explicit: str | None, src: str) -> dict[str, Any] | None:
    def name(s: dict[str, Any]) -> str:
        return _first(s["info"], "name")

    if explicit is not None:
        hits = [s for s in streams if name(s) == explicit]
        if not hits:
            raise RecordingError(src, f"no stream named {explicit!r} for {role}; streams: {[name(s) for s in streams]}")
        return hits[0]
    by_type = [s for s in streams if _first(s["info"], "type").strip().lower() in _TYPES[role]]
    hits = by_type or [s for s in streams if _NAME_HINT[role] in name(s).lower()]
    if len(hits) > 1:
        raise RecordingError(src, f"several candidate {role} streams {[name(s) for s in hits]}; choose one by name")
    return hits[0] if hits else None


def _as_array(stream: dict[str, Any], src: str) -> tuple[np.ndarray, np.ndarray]:
    ts = np.asarray(stream["time_stamps"], dtype=np.float64)
    try:
        x = np.asarray(stream["time_series"], dtype=np.float64)
    except (TypeError, ValueError):
        raise RecordingError(src, f"stream {_first(stream['info'], 'name')!r} is not numeric") from None
    if x.ndim == 1:
        x = x[:, None]
    return ts, x


def read_xdf(
    path: str | Path,
    *,
    emg: str | None = None,
    angles: str | None = None,
    force: str | None = None,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
    break_threshold_s: float = 1.0,
    break_threshold_samples: float = 500,
) -> Recording:
    """Read EMG (and angle / force streams if present) from an XDF file, on the EMG clock.

    Parameters
    ----------
    path : str or Path
        ``.xdf`` or ``.xdfz`` file.
    emg, angles, force : str, optional
        Stream names to use for each role (default: found by type/name, see module docstring).
    tolerances : ValidationConfig
        Validation thresholds.
    break_threshold_s, break_threshold_samples : float
        pyxdf's dejitter segment break: a step longer than ``max(s, samples / nominal rate)``
        starts a new segment (pyxdf's defaults). Such a break stays a visible gap and is an
        error; shorter gaps are absorbed by the linear fit and show up as a warning that the
        time stamps' rate differs from the nominal one.

    Returns
    -------
    Recording
        EMG in mV, angles in deg, force in N, sampled at the EMG stream's nominal rate.

    Raises
    ------
    RecordingError
        No EMG stream, ambiguous streams, non-numeric streams, unknown units, no time overlap,
        or any validation error.
    """
    import pyxdf

    p = Path(path)
    src = str(p)
    try:
        streams, _ = pyxdf.load_xdf(
            str(p), synchronize_clocks=True, dejitter_timestamps=True,
            jitter_break_threshold_seconds=break_threshold_s, jitter_break_threshold_samples=break_threshold_samples,
        )
    except Exception as e:  # pyxdf raises bare Exceptions/IOError for broken files
        raise RecordingError(src, f"cannot read XDF: {e}") from e
    streams = [s for s in streams if len(s.get("time_stamps", [])) > 0]
    s_emg = _pick(streams, "emg", emg, src)
    if s_emg is None:
        names = [(_first(s["info"], "name"), _first(s["info"], "type")) for s in streams]
        raise RecordingError(src, f"no EMG stream found (need type 'EMG' or 'emg' in the name); streams: {names}")
    s_ang = _pick([s for s in streams if s is not s_emg], "angles", angles, src)
    s_frc = _pick([s for s in streams if s is not s_emg and s is not s_ang], "force", force, src)
    warnings: list[str] = []

    ts_e, x_e = _as_array(s_emg, src)
    labels_e, units_e = _channels(s_emg)
    check_finite(x_e, labels_e, source=src, t=ts_e)
    unit = (units_e[0] if units_e else "").strip().lower()
    if unit == "":
        warnings.append(f"{src}: EMG stream has no unit; assumed mV")
        scale = 1.0
    elif unit in _EMG_SCALE_TO_MV:
        scale = _EMG_SCALE_TO_MV[unit]
    else:
        raise RecordingError(src, f"EMG unit {units_e[0]!r} not understood (use V, mV or uV)", column=labels_e[0])
    x_e = x_e * scale
    srate = float(_first(s_emg["info"], "nominal_srate", "0") or 0)

    others: list[tuple[str, np.ndarray, np.ndarray, list[str]]] = []
    for role, s in (("angles", s_ang), ("force", s_frc)):
        if s is None:
            continue
        ts, x = _as_array(s, src)
        labels, units = _channels(s)
        check_finite(x, labels, source=src, t=ts)
        if role == "force":
            low = [lab.lower() for lab in labels]
            if all(a in low for a in ("fx", "fy", "fz")) and len(labels) > 3:
                idx = [low.index(a) for a in ("fx", "fy", "fz")]
                x, labels, units = x[:, idx], [labels[i] for i in idx], [units[i] for i in idx]
            bad = [u for u in units if u.strip() and u.strip().lower() not in ("n", "newton", "newtons")]
            if bad:
                raise RecordingError(src, f"force unit {bad[0]!r} not understood (need N)")
        else:
            ulow = [u.strip().lower() for u in units]
            if all(u in ("rad", "radian", "radians") for u in ulow) and ulow:
                x = np.rad2deg(x)
            elif any(u and u not in ("deg", "degree", "degrees", "°") for u in ulow):
                raise RecordingError(src, f"angle unit {units[0]!r} not understood (use deg or rad)")
        if ts.shape[0] < 2:
            raise RecordingError(src, f"{role} stream {_first(s['info'], 'name')!r} has fewer than 2 samples")
        others.append((role, ts, x, labels))

    if others:
        try:
            start, stop = overlap(ts_e, *(o[1] for o in others))
        except ValueError as e:
            raise RecordingError(src, str(e)) from None
        keep = (ts_e >= start) & (ts_e <= stop)
        dropped = int((~keep).sum())
        if dropped:
            warnings.append(f"{src}: {dropped} EMG sample(s) outside the span shared with the other streams were dropped")
        ts_e, x_e = ts_e[keep], x_e[keep]
    if ts_e.shape[0] < 2:
        raise RecordingError(src, "fewer than 2 EMG samples in the span shared by the streams")
    fs = srate if srate > 0 else float(f"{1.0 / float(np.median(np.diff(ts_e))):.9g}")
    aligned: dict[str, tuple[np.ndarray, list[str]]] = {}
    for role, ts, x, labels in others:
        try:
            aligned[role] = (align_to_clock(ts, x, ts_e), labels)
        except ValueError as e:
            raise RecordingError(src, f"{role} stream: {e}") from None
    t0 = float(ts_e[0])
    ang = aligned.get("angles")
    frc = aligned.get("force")
    rec = Recording(
        t=ts_e - t0,
        emg=x_e,
        fs_hz=fs,
        angles=None if ang is None else ang[0],
        force=None if frc is None else frc[0],
        emg_names=tuple(labels_e),
        angle_names=() if ang is None else tuple(ang[1]),
        force_names=() if frc is None else tuple(frc[1]),
        meta={
            "source": src,
            "format": "xdf",
            "xdf_t0_s": t0,
            "xdf_streams": {role: _first(s["info"], "name") for role, s in
                            (("emg", s_emg), ("angles", s_ang), ("force", s_frc)) if s is not None},
            "warnings": warnings,
        },
    )
    return with_warnings(rec, validate_recording(rec, source=src, tolerances=tolerances))


# ---------------------------------------------------------------------------- writer
def _varlen(n: int) -> bytes:
    if n < 256:
        return b"\x01" + struct.pack("<B", n)
    if n < 2**32:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def _chunk(tag: int, content: bytes) -> bytes:
    return _varlen(len(content) + 2) + struct.pack("<H", tag) + content


def _stream_header_xml(s: XdfStream) -> bytes:
    k = np.asarray(s.time_series).reshape(len(s.time_stamps), -1).shape[1]
    labels = list(s.labels) or [f"ch{i + 1}" for i in range(k)]
    units = list(s.units) or [""] * k
    chans = "".join(f"<channel><label>{escape(lab)}</label><unit>{escape(u)}</unit></channel>"
                    for lab, u in zip(labels, units, strict=True))
    xml = (
        '<?xml version="1.0"?><info>'
        f"<name>{escape(s.name)}</name><type>{escape(s.type)}</type><channel_count>{k}</channel_count>"
        f"<nominal_srate>{s.nominal_srate!r}</nominal_srate><channel_format>double64</channel_format>"
        f"<source_id>{escape(s.source_id)}</source_id><created_at>0</created_at>"
        f"<desc><channels>{chans}</channels></desc></info>"
    )
    return xml.encode("utf-8")


def write_xdf(streams: Sequence[XdfStream], path: str | Path, *, chunk_samples: int = 1000) -> Path:
    """Write numeric streams to an XDF 1.0 file (atomically).

    Parameters
    ----------
    streams : sequence of XdfStream
        Streams to write (float64 values, explicit time stamps on every sample).
    path : str or Path
        Target ``.xdf``.
    chunk_samples : int
        Samples per [Samples] chunk.
    """
    p = Path(path)
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        fh.write(b"XDF:")
        fh.write(_chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>'))
        for sid, s in enumerate(streams, start=1):
            fh.write(_chunk(2, struct.pack("<I", sid) + _stream_header_xml(s)))
        for sid, s in enumerate(streams, start=1):
            ts = np.asarray(s.time_stamps, dtype=np.float64)
            x = np.asarray(s.time_series, dtype="<f8").reshape(ts.shape[0], -1)
            for a in range(0, ts.shape[0], chunk_samples):
                body = bytearray()
                b = min(a + chunk_samples, ts.shape[0])
                body += struct.pack("<I", sid) + _varlen(b - a)
                for i in range(a, b):
                    body += b"\x08" + struct.pack("<d", ts[i]) + x[i].tobytes()
                fh.write(_chunk(3, bytes(body)))
            for when in (ts[0], ts[-1]):
                fh.write(_chunk(4, struct.pack("<I", sid) + struct.pack("<dd", when, 0.0)))
        for sid, s in enumerate(streams, start=1):
            ts = np.asarray(s.time_stamps, dtype=np.float64)
            footer = (f'<?xml version="1.0"?><info><first_timestamp>{ts[0]!r}</first_timestamp>'
                      f"<last_timestamp>{ts[-1]!r}</last_timestamp><sample_count>{ts.shape[0]}</sample_count>"
                      "</info>").encode()
            fh.write(_chunk(6, struct.pack("<I", sid) + footer))
    return p

"""Read and write recordings; the format follows the file extension.

=================  ======  =====  ==========================================================
extension          read    write  content
=================  ======  =====  ==========================================================
``.csv``           yes     yes    the interchange contract: arrays and column names only
``.npz``           yes     yes    native: arrays, names, units, rate, metadata (lossless)
``.h5``/``.hdf5``  yes     yes    native, same content as ``.npz``
``.xdf``/``.xdfz`` yes     no     Lab Streaming Layer recordings (:mod:`myocollab.data.xdf`)
=================  ======  =====  ==========================================================

The CSV contract: one header line, comma separated, no quotes, then one row per sample::

    t,emg1,emg2,emg3,emg4,emg5,emg6,elbow,shoulder_x,shoulder_y,shoulder_z,fx,fy,fz

``t`` in s (uniformly sampled; the rate is inferred as ``(n - 1) / (t[-1] - t[0])``), EMG in mV
(any number of channels ``emg1..emgC``), angles in degrees, force in N. The angle block and the
force block are each optional (all of it or none). Other headers are read through a
:class:`~myocollab.data.columns.ColumnMap`. Values are written with Python's shortest
round-trip repr, so a CSV round trip is exact. The writer names EMG columns ``emg1..emgC``
whatever the channel names and (by default) writes a JSON sidecar ``<name>.csv.json`` with
the channel names, units, exact rate and metadata, which the reader applies when present.

Every reader validates (:func:`myocollab.data.validate.validate_recording`): errors raise
:class:`~myocollab.data.validate.RecordingError`, warnings are appended to
``rec.meta["warnings"]``. Every writer writes to a temporary file and renames it into place,
so a failed write never leaves a partial file (an existing file is replaced only on success).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.data._atomic import atomic_path
from myocollab.data.columns import ColumnMap
from myocollab.data.csvtable import read_csv_table
from myocollab.data.recording import Recording
from myocollab.data.validate import (
    DEFAULT_VALIDATION,
    RecordingError,
    ValidationConfig,
    check_finite,
    check_time_axis,
    validate_recording,
    with_warnings,
)

#: Version of the native (.npz / .h5) layout; readers accept this version and older.
SCHEMA_VERSION: int = 1
#: Value of the ``format`` field of native files.
NATIVE_FORMAT: str = "myocollab.recording"
#: Units the CSV contract implies.
CONTRACT_UNITS: dict[str, str] = {"emg": "mV", "angles": "deg", "force": "N", "t": "s"}
#: Value of the ``format`` field of a CSV's JSON sidecar.
SIDECAR_FORMAT: str = "myocollab.csv-sidecar"

CSV_SUFFIXES = (".csv",)
NPZ_SUFFIXES = (".npz",)
H5_SUFFIXES = (".h5", ".hdf5")
XDF_SUFFIXES = (".xdf", ".xdfz")


def _suffix(path: Path) -> str:
    name = path.name.lower()
    if name.endswith(".xdf.gz"):
        return ".xdfz"
    return path.suffix.lower()


# ---------------------------------------------------------------------------- public API
def read_recording(
    path: str | Path,
    columns: ColumnMap | None = None,
    *,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
) -> Recording:
    """Read a recording; the format follows the extension (see module docstring).

    Parameters
    ----------
    path : str or Path
        File to read.
    columns : ColumnMap, optional
        CSV only: which columns are time, EMG, angles and force. None: the contract header
        (any number of ``emgK`` columns; angles and force optional).
    tolerances : ValidationConfig
        Validation thresholds.

    Returns
    -------
    Recording
        Validated; warnings in ``meta["warnings"]``.

    Raises
    ------
    RecordingError
        Unreadable or invalid file (message names file, column, row where known).
    """
    p = Path(path)
    suffix = _suffix(p)
    if not p.exists():
        raise RecordingError(str(p), "file not found")
    if columns is not None and suffix not in CSV_SUFFIXES:
        raise RecordingError(str(p), "a column map applies to CSV files only")
    if suffix in CSV_SUFFIXES:
        return _read_csv(p, columns, tolerances)
    if suffix in NPZ_SUFFIXES:
        return _finish(_read_npz(p), str(p), tolerances)
    if suffix in H5_SUFFIXES:
        return _finish(_read_h5(p), str(p), tolerances)
    if suffix in XDF_SUFFIXES:
        from myocollab.data.xdf import read_xdf

        return read_xdf(p, tolerances=tolerances)
    raise RecordingError(str(p), f"unknown recording format '{p.suffix}' (use .csv, .npz, .h5/.hdf5 or .xdf)")


def write_recording(
    rec: Recording,
    path: str | Path,
    *,
    validate: bool = True,
    sidecar: bool = True,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
) -> Path:
    """Write ``rec`` to ``path`` atomically; the format follows the extension.

    Parameters
    ----------
    rec : Recording
        The recording.
    path : str or Path
        Target (``.csv``, ``.npz``, ``.h5``/``.hdf5``). Parent folders are created; an existing
        file is replaced only when the write succeeded.
    validate : bool
        Refuse to write a recording that would not read back (NaN, bad clock, absurd values).
    sidecar : bool
        CSV only: also write ``<name>.csv.json`` (column roles, units, exact rate, metadata), so
        the CSV reads back losslessly whatever its names and units. Without it the CSV must
        follow the contract names (or be read with a column map) and its units are taken as
        the contract's. An existing sidecar is removed when ``sidecar=False``.
    tolerances : ValidationConfig
        Thresholds used when ``validate`` is on.

    Returns
    -------
    Path
        The written path.

    Raises
    ------
    RecordingError
        Invalid recording (when ``validate``), or unsupported extension.
    ValueError
        ``meta`` is not JSON-serialisable (native formats).
    """
    p = Path(path)
    suffix = _suffix(p)
    writers = {**dict.fromkeys(CSV_SUFFIXES, _write_csv), **dict.fromkeys(NPZ_SUFFIXES, _write_npz),
               **dict.fromkeys(H5_SUFFIXES, _write_h5)}
    if suffix not in writers:
        hint = " (XDF is read-only here)" if suffix in XDF_SUFFIXES else ""
        raise RecordingError(str(p), f"cannot write format '{p.suffix}'{hint}; use .csv, .npz or .h5")
    if validate:
        validate_recording(rec, source=f"{p} (writing)", tolerances=tolerances)
    if suffix in CSV_SUFFIXES:
        sc = sidecar_path(p)
        if sidecar:
            doc = json.loads(_header_json(rec))
            doc = {"format": SIDECAR_FORMAT, "schema_version": SCHEMA_VERSION, "fs_hz": rec.fs_hz,
                   "columns": csv_columns_of(rec).to_dict(),
                   "names": {"emg": list(rec.emg_names), "angles": list(rec.angle_names),
                             "force": list(rec.force_names)},
                   "units": doc["units"], "meta": doc["meta"]}
            with atomic_path(p) as tmp, atomic_path(sc) as tmp_sc:
                writers[suffix](rec, tmp)
                tmp_sc.write_text(json.dumps(doc, indent=1), encoding="utf-8")
            return p
        with atomic_path(p) as tmp:
            writers[suffix](rec, tmp)
        if sc.exists():
            sc.unlink()
        return p
    with atomic_path(p) as tmp:
        writers[suffix](rec, tmp)
    return p


def csv_columns_of(rec: Recording) -> ColumnMap:
    """The columns of the CSV written from ``rec``.

    EMG columns are always the contract's ``emg1..emgC`` (positional; the recording's channel
    names go to the sidecar); angle and force columns keep the recording's names (the contract's
    when they are canonical).
    """
    return ColumnMap.for_names(tuple(f"emg{i}" for i in range(1, rec.n_channels + 1)), rec.angle_names,
                               rec.force_names)


# ---------------------------------------------------------------------------- helpers
def _finish(rec: Recording, source: str, tolerances: ValidationConfig, header_lines: int | None = None) -> Recording:
    warnings = validate_recording(rec, source=source, tolerances=tolerances, header_lines=header_lines)
    return with_warnings(rec, warnings)


def _header_json(rec: Recording) -> str:
    try:
        json.dumps(rec.meta)
    except (TypeError, ValueError) as e:
        bad = [k for k, v in rec.meta.items() if not _json_ok(v)]
        raise ValueError(f"Recording.meta is not JSON-serialisable (key(s) {bad}): {e}") from e
    return json.dumps(
        {
            "format": NATIVE_FORMAT,
            "schema_version": SCHEMA_VERSION,
            "fs_hz": rec.fs_hz,
            "emg_names": list(rec.emg_names),
            "angle_names": list(rec.angle_names),
            "force_names": list(rec.force_names),
            "units": rec.units,
            "meta": rec.meta,
        }
    )


def _json_ok(v: Any) -> bool:
    try:
        json.dumps(v)
        return True
    except (TypeError, ValueError):
        return False


def _from_header(src: str, header: dict[str, Any], arrays: dict[str, np.ndarray | None]) -> Recording:
    if header.get("format") != NATIVE_FORMAT:
        raise RecordingError(src, f"not a myocollab recording (format field {header.get('format')!r})")
    version = header.get("schema_version")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        raise RecordingError(src, f"schema_version {version!r} is newer than this myocollab ({SCHEMA_VERSION}); upgrade")
    t, emg = arrays.get("t"), arrays.get("emg")
    if t is None or emg is None:
        raise RecordingError(src, "native file lacks the 't' or 'emg' array")
    try:
        return Recording(
            t=t,
            emg=emg,
            fs_hz=float(header["fs_hz"]),
            angles=arrays.get("angles"),
            force=arrays.get("force"),
            emg_names=tuple(header.get("emg_names", ())),
            angle_names=tuple(header.get("angle_names", ())),
            force_names=tuple(header.get("force_names", ())),
            units=dict(header.get("units", CONTRACT_UNITS)),
            meta=dict(header.get("meta", {})),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise RecordingError(src, f"inconsistent native file: {e}") from e


# ---------------------------------------------------------------------------- CSV
def sidecar_path(path: str | Path) -> Path:
    """The JSON sidecar of a CSV recording: ``<name>.csv`` -> ``<name>.csv.json``."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def _read_sidecar(p: Path) -> dict[str, Any] | None:
    sc = sidecar_path(p)
    if not sc.exists():
        return None
    try:
        d = json.loads(sc.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise RecordingError(str(sc), f"cannot read the CSV sidecar: {e}") from e
    if not isinstance(d, dict) or d.get("format") != SIDECAR_FORMAT:
        raise RecordingError(str(sc), "not a myocollab CSV sidecar (format field missing or wrong)")
    if not isinstance(d.get("schema_version"), int) or d["schema_version"] > SCHEMA_VERSION:
        raise RecordingError(str(sc), f"schema_version {d.get('schema_version')!r} is newer than this myocollab")
    return d


def _read_csv(p: Path, columns: ColumnMap | None, tolerances: ValidationConfig) -> Recording:
    src = str(p)
    table = read_csv_table(p)
    sidecar = _read_sidecar(p) if columns is None else None
    units = dict(CONTRACT_UNITS)
    meta: dict[str, Any] = {"source": src, "format": "csv", "warnings": []}
    fs_stored: float | None = None
    if sidecar is not None:
        try:
            columns = ColumnMap.from_dict(sidecar["columns"])
        except (KeyError, ValueError) as e:
            raise RecordingError(str(sidecar_path(p)), f"bad column map in sidecar: {e}") from None
        units = dict(sidecar.get("units", units))
        meta = dict(sidecar.get("meta", meta))
        fs_stored = float(sidecar["fs_hz"]) if "fs_hz" in sidecar else None
        extra = table.require(columns.columns, hint=f" (columns listed in {sidecar_path(p).name})")
        if extra:
            raise RecordingError(src, f"column(s) {', '.join(repr(c) for c in extra)} are not listed in the "
                                      f"sidecar {sidecar_path(p).name}", column=extra[0])
        cmap = columns
    elif columns is None:
        try:
            cmap = ColumnMap.from_contract_header(table.header)
        except ValueError as e:
            raise RecordingError(src, f"{e}. Header: {','.join(table.header)}") from None
        extra = table.require(cmap.columns)
        if extra:
            raise RecordingError(
                src,
                f"column(s) {', '.join(repr(c) for c in extra)} are not in the CSV contract; to read the file "
                f"anyway map the columns explicitly, e.g. --columns \"{cmap.to_spec()}\"",
                column=extra[0],
            )
    else:
        cmap = columns
        extra = table.require(cmap.columns, hint=f" (column map: {cmap.to_spec()})")
        if extra:
            meta["warnings"] = [f"{src}: column(s) {', '.join(repr(c) for c in extra)} not mapped, ignored"]
    data = table.numeric(cmap.columns)
    check_finite(data, cmap.columns, source=src, t=data[:, 0] if cmap.t is not None else None,
                 header_lines=table.header_lines)
    k = 0
    if cmap.t is not None:
        t = data[:, 0]
        k = 1
    else:
        assert cmap.fs_hz is not None
        t = np.arange(table.n_rows) / cmap.fs_hz
    n_e, n_a, n_f = len(cmap.emg), len(cmap.angles), len(cmap.force)
    emg = data[:, k : k + n_e]
    angles = data[:, k + n_e : k + n_e + n_a] if n_a else None
    force = data[:, k + n_e + n_a : k + n_e + n_a + n_f] if n_f else None
    if cmap.fs_hz is not None:
        fs = cmap.fs_hz
    else:
        fs, _ = check_time_axis(t, source=src, cfg=tolerances, time_name=cmap.t or "t", header_lines=table.header_lines)
        if fs_stored is not None and abs(fs_stored - fs) <= 1e-6 * fs:
            fs = fs_stored  # exact rate from the sidecar when the time stamps agree with it
    names = {"emg": cmap.emg, "angles": cmap.angles, "force": cmap.force}
    if sidecar is not None:
        for role, cols in names.items():
            given = tuple(sidecar.get("names", {}).get(role, cols))
            if len(given) != len(cols):
                raise RecordingError(str(sidecar_path(p)), f"sidecar lists {len(given)} {role} names for "
                                                           f"{len(cols)} columns")
            names[role] = given
    rec = Recording(
        t=t, emg=emg, fs_hz=fs, angles=angles, force=force,
        emg_names=names["emg"], angle_names=names["angles"], force_names=names["force"],
        units=units, meta=meta,
    )
    return _finish(rec, src, tolerances, header_lines=table.header_lines)


def _write_csv(rec: Recording, tmp: Path) -> None:
    """The CSV table only (the sidecar is written by :func:`write_recording`)."""
    names = csv_columns_of(rec).columns
    if len(set(names)) != len(names):
        raise RecordingError(str(tmp), f"duplicate column names would be written: {names}")
    bad = [n for n in names if ("," in n or "\n" in n or n != n.strip() or not n)]
    if bad:
        raise RecordingError(str(tmp), f"column name(s) {bad} cannot be written to CSV (comma, newline or spaces)")
    parts = [rec.t[:, None], rec.emg]
    if rec.angles is not None:
        parts.append(rec.angles)
    if rec.force is not None:
        parts.append(rec.force)
    table = np.hstack(parts).tolist()
    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(names) + "\n")
        for row in table:
            fh.write(",".join(map(repr, row)) + "\n")


# ---------------------------------------------------------------------------- NPZ
def _write_npz(rec: Recording, tmp: Path) -> None:
    arrays: dict[str, np.ndarray] = {"t": rec.t, "emg": rec.emg, "header": np.array(_header_json(rec))}
    if rec.angles is not None:
        arrays["angles"] = rec.angles
    if rec.force is not None:
        arrays["force"] = rec.force
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]


def _read_npz(p: Path) -> Recording:
    src = str(p)
    try:
        with np.load(p, allow_pickle=False) as z:
            if "header" not in z.files:
                raise RecordingError(src, "not a myocollab .npz recording (no 'header' entry)")
            header = json.loads(str(z["header"]))
            arrays = {k: (np.asarray(z[k]) if k in z.files else None) for k in ("t", "emg", "angles", "force")}
    except RecordingError:
        raise
    except (OSError, ValueError, json.JSONDecodeError) as e:
        raise RecordingError(src, f"cannot read .npz: {e}") from e
    return _from_header(src, header, arrays)


# ---------------------------------------------------------------------------- HDF5
def _write_h5(rec: Recording, tmp: Path) -> None:
    import h5py

    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = NATIVE_FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["fs_hz"] = rec.fs_hz
        f.attrs["header"] = _header_json(rec)
        f.create_dataset("t", data=rec.t)
        f.create_dataset("emg", data=rec.emg).attrs["names"] = json.dumps(list(rec.emg_names))
        if rec.angles is not None:
            f.create_dataset("angles", data=rec.angles).attrs["names"] = json.dumps(list(rec.angle_names))
        if rec.force is not None:
            f.create_dataset("force", data=rec.force).attrs["names"] = json.dumps(list(rec.force_names))


def _read_h5(p: Path) -> Recording:
    import h5py

    src = str(p)
    try:
        with h5py.File(p, "r") as f:
            if "header" not in f.attrs:
                raise RecordingError(src, "not a myocollab HDF5 recording (no 'header' attribute)")
            raw = f.attrs["header"]
            header = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
            arrays = {k: (np.asarray(f[k][()]) if k in f else None) for k in ("t", "emg", "angles", "force")}
    except RecordingError:
        raise
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        raise RecordingError(src, f"cannot read HDF5: {e}") from e
    return _from_header(src, header, arrays)


# ---------------------------------------------------------------------------- any source
#: Input formats understood by :func:`read_any` (``auto`` picks one from the path).
SOURCE_FORMATS: tuple[str, ...] = ("auto", "csv", "npz", "h5", "xdf", "dutra", "atusa", "jiruifu")
_ATUSA_HEADER = ("Fz",) + tuple(f"emg{i}" for i in range(8))


def detect_format(path: str | Path) -> str:
    """The :data:`SOURCE_FORMATS` entry ``auto`` resolves to for ``path``.

    Folders are the Jiruifu layout, ``.mat`` files Dutra, CSV files whose header is exactly
    ``Fz,emg0..emg7`` Atusa, other CSV files the contract; ``.npz``/``.h5``/``.xdf`` by extension.
    """
    p = Path(path)
    if p.is_dir():
        return "jiruifu"
    s = _suffix(p)
    if s == ".mat":
        return "dutra"
    if s in CSV_SUFFIXES:
        try:
            with open(p, encoding="utf-8-sig") as fh:
                first = fh.readline()
        except (OSError, UnicodeDecodeError):
            return "csv"
        return "atusa" if tuple(h.strip() for h in first.split(",")) == _ATUSA_HEADER else "csv"
    if s in NPZ_SUFFIXES:
        return "npz"
    if s in H5_SUFFIXES:
        return "h5"
    if s in XDF_SUFFIXES:
        return "xdf"
    raise RecordingError(str(p), f"cannot tell the format of '{p.name}'; pass one of {', '.join(SOURCE_FORMATS[1:])}")


def read_any(
    path: str | Path,
    format: str = "auto",
    columns: ColumnMap | None = None,
    *,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
) -> Recording:
    """Read a recording of any supported kind: native/CSV/XDF files or a shared real dataset.

    Parameters
    ----------
    path : str or Path
        File (or, for ``jiruifu``, folder).
    format : str
        One of :data:`SOURCE_FORMATS`; ``auto`` uses :func:`detect_format`.
    columns : ColumnMap, optional
        Column map for ``csv``.
    tolerances : ValidationConfig
        Validation thresholds.
    """
    from myocollab.data import realdata

    fmt = detect_format(path) if format == "auto" else format
    if fmt not in SOURCE_FORMATS:
        raise RecordingError(str(path), f"unknown format {format!r}; use one of {', '.join(SOURCE_FORMATS)}")
    if columns is not None and fmt != "csv":
        raise RecordingError(str(path), f"--columns applies to generic CSV files, not to format {fmt!r}")
    if not Path(path).exists():
        raise RecordingError(str(path), "file not found")
    if fmt == "dutra":
        return realdata.load_dutra_mat(path, tolerances=tolerances)
    if fmt == "atusa":
        return realdata.load_atusa_csv(path, tolerances=tolerances)
    if fmt == "jiruifu":
        return realdata.load_jiruifu(path, tolerances=tolerances)
    expected = {"csv": CSV_SUFFIXES, "npz": NPZ_SUFFIXES, "h5": H5_SUFFIXES, "xdf": XDF_SUFFIXES}[fmt]
    if _suffix(Path(path)) not in expected:
        raise RecordingError(str(path), f"format {fmt!r} expects a {'/'.join(expected)} file")
    return read_recording(path, columns, tolerances=tolerances)

"""Leader-follower demonstrations: hand force and the velocity the expert commanded.

A :class:`Demonstration` is one demonstrated trial: time, the operator's hand force (N, robot
base frame) and the robot end-effector velocity (m/s). The skill criteria (Eq. 11-16) and the
imitation part of the controller learn from lists of them.

CSV contract::

    [demo,]t,fx,fy,fz,vx,vy,vz

``t`` in s (strictly increasing and uniformly sampled within a demonstration; it may restart
for the next one), force in N, velocity in m/s. The optional ``demo`` column holds an id (any
text without commas) so that one file can hold several demonstrations; the rows of one
demonstration must be contiguous. Without a ``demo`` column the file is one demonstration.
Native ``.npz`` / ``.h5`` files hold the same arrays plus each demonstration's metadata.

Validation reuses :mod:`myocollab.data.validate`: the same clock rules (monotonic, no repeated
stamps, no gaps, jitter warning), NaN/inf, non-numeric cells, force beyond 500 N and velocity
beyond ``velocity_abs_max_m_s``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.data._atomic import atomic_path
from myocollab.data.csvtable import read_csv_table
from myocollab.data.validate import (
    DEFAULT_VALIDATION,
    RecordingError,
    ValidationConfig,
    check_abs_limit,
    check_finite,
    check_length,
    check_time_axis,
    merge_warnings,
)

#: The CSV columns (after the optional ``demo`` id column).
DEMO_COLUMNS: tuple[str, ...] = ("t", "fx", "fy", "fz", "vx", "vy", "vz")
DEMO_FORMAT = "myocollab.demos"
DEMO_SCHEMA_VERSION = 1


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstrated trial.

    Attributes
    ----------
    t : ndarray, shape (N,), s
        Sample times, strictly increasing.
    force : ndarray, shape (N, 3), N
        Operator hand force (fx, fy, fz), robot base frame.
    velocity : ndarray, shape (N, 3), m/s
        End-effector velocity (vx, vy, vz) of the demonstration.
    meta : dict
        ``demo_id`` (str), ``fs_hz``, ``source``, ``warnings`` and anything JSON-serialisable.
    """

    t: np.ndarray
    force: np.ndarray
    velocity: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        f = np.asarray(self.force, dtype=np.float64)
        v = np.asarray(self.velocity, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"Demonstration.t must be 1-D, got shape {t.shape}")
        for name, a in (("force", f), ("velocity", v)):
            if a.shape != (t.shape[0], 3):
                raise ValueError(f"Demonstration.{name} must have shape ({t.shape[0]}, 3), got {a.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "velocity", v)
        meta = dict(self.meta)
        meta.setdefault("warnings", [])
        object.__setattr__(self, "meta", meta)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def fs_hz(self) -> float:
        """Sample rate, Hz: ``meta["fs_hz"]`` or ``(N - 1) / (t[-1] - t[0])``."""
        if "fs_hz" in self.meta:
            return float(self.meta["fs_hz"])
        return float((self.n_samples - 1) / (self.t[-1] - self.t[0]))

    @property
    def demo_id(self) -> str:
        return str(self.meta.get("demo_id", ""))

    def equals(self, other: Demonstration) -> bool:
        """Exact equality of arrays and metadata."""
        return (
            np.array_equal(self.t, other.t)
            and np.array_equal(self.force, other.force)
            and np.array_equal(self.velocity, other.velocity)
            and self.meta == other.meta
        )


def validate_demonstration(
    demo: Demonstration,
    *,
    source: str,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
    rows: tuple[int, int] | None = None,
) -> tuple[float, list[str]]:
    """Check one demonstration; return ``(fs_hz, warnings)``, raise :class:`RecordingError`.

    ``rows`` = (first data row - 1, header lines) locates errors in a multi-demo CSV.
    """
    label = source if not demo.demo_id else f"{source} (demo {demo.demo_id})"
    offset, header_lines = rows if rows is not None else (0, None)
    hl = None if header_lines is None else header_lines + offset
    check_length(demo.n_samples, source=label, cfg=tolerances)
    try:
        fs, warnings = check_time_axis(demo.t, source=label, cfg=tolerances, header_lines=hl)
        check_finite(demo.force, ("fx", "fy", "fz"), source=label, t=demo.t, header_lines=hl)
        check_finite(demo.velocity, ("vx", "vy", "vz"), source=label, t=demo.t, header_lines=hl)
        check_abs_limit(demo.force, ("fx", "fy", "fz"), tolerances.force_abs_max_n, what="force", unit="N",
                        source=label, t=demo.t, header_lines=hl)
        check_abs_limit(demo.velocity, ("vx", "vy", "vz"), tolerances.velocity_abs_max_m_s, what="velocity",
                        unit="m/s", source=label, t=demo.t, header_lines=hl)
    except RecordingError as e:
        if offset and e.row is not None:  # rows within the whole file, not the demo
            raise RecordingError(e.file, e.reason, column=e.column, row=e.row + offset, line=e.line,
                                 time_s=e.time_s) from None
        raise
    return fs, warnings


def _with(demo: Demonstration, fs: float, warnings: list[str], **meta: Any) -> Demonstration:
    new_meta = {**demo.meta, **meta, "warnings": merge_warnings(demo.meta.get("warnings", []), warnings)}
    new_meta.setdefault("fs_hz", fs)
    return Demonstration(demo.t, demo.force, demo.velocity, new_meta)


# ---------------------------------------------------------------------------- read
def read_demos(path: str | Path, *, tolerances: ValidationConfig = DEFAULT_VALIDATION) -> list[Demonstration]:
    """Read demonstrations from ``.csv``, ``.npz`` or ``.h5``/``.hdf5``.

    Returns
    -------
    list of Demonstration
        In file order, each validated (warnings in ``meta["warnings"]``; ``meta["demo_id"]`` set).

    Raises
    ------
    RecordingError
        Any table or validation error (file, demo, column and row named).
    """
    p = Path(path)
    if not p.exists():
        raise RecordingError(str(p), "file not found")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return _read_demos_csv(p, tolerances)
    if suffix == ".npz":
        raw = _read_demos_npz(p)
    elif suffix in (".h5", ".hdf5"):
        raw = _read_demos_h5(p)
    else:
        raise RecordingError(str(p), f"unknown demonstrations format '{p.suffix}' (use .csv, .npz or .h5)")
    out = []
    for d in raw:
        fs, warnings = validate_demonstration(d, source=str(p), tolerances=tolerances)
        out.append(_with(d, fs, warnings))
    if not out:
        raise RecordingError(str(p), "the file holds no demonstrations")
    return out


def _read_demos_csv(p: Path, tolerances: ValidationConfig) -> list[Demonstration]:
    src = str(p)
    table = read_csv_table(p)
    has_id = "demo" in table.header
    wanted = (("demo",) if has_id else ()) + DEMO_COLUMNS
    extra = table.require(wanted, hint=" (demonstrations need [demo,]t,fx,fy,fz,vx,vy,vz)")
    if extra:
        raise RecordingError(src, f"column(s) {', '.join(repr(c) for c in extra)} are not part of the "
                                  f"demonstration contract [demo,]t,fx,fy,fz,vx,vy,vz", column=extra[0])
    data = table.numeric(DEMO_COLUMNS)
    if has_id:
        ids = table.text_column("demo")
        if any(not i for i in ids):
            r = ids.index("") + 1
            raise RecordingError(src, "empty demo id", column="demo", row=r, line=r + table.header_lines)
    else:
        ids = ["0"] * table.n_rows
    # contiguous groups
    groups: list[tuple[str, int, int]] = []
    start = 0
    for i in range(1, len(ids) + 1):
        if i == len(ids) or ids[i] != ids[start]:
            groups.append((ids[start], start, i))
            start = i
    seen: set[str] = set()
    for gid, a, _ in groups:
        if gid in seen:
            raise RecordingError(src, f"rows of demo {gid!r} are not contiguous (it appears again here)",
                                 column="demo", row=a + 1, line=a + 1 + table.header_lines)
        seen.add(gid)
    out = []
    for gid, a, b in groups:
        d = Demonstration(data[a:b, 0], data[a:b, 1:4], data[a:b, 4:7],
                          {"demo_id": gid, "source": src})
        fs, warnings = validate_demonstration(d, source=src, tolerances=tolerances, rows=(a, table.header_lines))
        out.append(_with(d, fs, warnings))
    return out


def _read_demos_npz(p: Path) -> list[Demonstration]:
    src = str(p)
    try:
        with np.load(p, allow_pickle=False) as z:
            if "header" not in z.files:
                raise RecordingError(src, "not a myocollab demonstrations .npz (no 'header' entry)")
            header = json.loads(str(z["header"]))
            _check_header(src, header)
            out = []
            for i, meta in enumerate(header["demos"]):
                out.append(Demonstration(z[f"d{i}_t"], z[f"d{i}_force"], z[f"d{i}_velocity"], meta))
    except RecordingError:
        raise
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        raise RecordingError(src, f"cannot read demonstrations .npz: {e}") from e
    return out


def _read_demos_h5(p: Path) -> list[Demonstration]:
    import h5py

    src = str(p)
    try:
        with h5py.File(p, "r") as f:
            if "header" not in f.attrs:
                raise RecordingError(src, "not a myocollab demonstrations HDF5 (no 'header' attribute)")
            raw = f.attrs["header"]
            header = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
            _check_header(src, header)
            out = []
            for i, meta in enumerate(header["demos"]):
                g = f[f"demo_{i:05d}"]
                out.append(Demonstration(g["t"][()], g["force"][()], g["velocity"][()], meta))
    except RecordingError:
        raise
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
        raise RecordingError(src, f"cannot read demonstrations HDF5: {e}") from e
    return out


def _check_header(src: str, header: dict[str, Any]) -> None:
    if header.get("format") != DEMO_FORMAT:
        raise RecordingError(src, f"not a myocollab demonstrations file (format {header.get('format')!r})")
    v = header.get("schema_version")
    if not isinstance(v, int) or v > DEMO_SCHEMA_VERSION:
        raise RecordingError(src, f"schema_version {v!r} is newer than this myocollab ({DEMO_SCHEMA_VERSION})")


# ---------------------------------------------------------------------------- write
def _ids(demos: Sequence[Demonstration]) -> list[str]:
    ids = [d.demo_id or str(i) for i, d in enumerate(demos)]
    if len(set(ids)) != len(ids):
        raise ValueError(f"demonstration ids must be unique, got {ids}")
    bad = [i for i in ids if "," in i or "\n" in i or i != i.strip()]
    if bad:
        raise ValueError(f"demonstration id(s) {bad} cannot be written (comma, newline or surrounding spaces)")
    return ids


def write_demos(
    demos: Sequence[Demonstration],
    path: str | Path,
    *,
    validate: bool = True,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
) -> Path:
    """Write demonstrations atomically to ``.csv``, ``.npz`` or ``.h5``.

    CSV gets a ``demo`` id column when there is more than one demonstration or the only one has
    a ``demo_id`` other than ``"0"`` (the id a file without the column reads back as); ids default
    to the position ``"0", "1", ...``. CSV holds arrays and ids only;
    the native formats also keep each demonstration's metadata.
    """
    p = Path(path)
    demos = list(demos)
    if not demos:
        raise ValueError("write_demos: no demonstrations to write")
    ids = _ids(demos)
    if validate:
        for d in demos:
            validate_demonstration(d, source=f"{p} (writing)", tolerances=tolerances)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        with_id = len(demos) > 1 or demos[0].demo_id not in ("", "0")
        with atomic_path(p) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(",".join((("demo",) if with_id else ()) + DEMO_COLUMNS) + "\n")
            for did, d in zip(ids, demos, strict=True):
                rows = np.hstack([d.t[:, None], d.force, d.velocity]).tolist()
                prefix = f"{did}," if with_id else ""
                for row in rows:
                    fh.write(prefix + ",".join(map(repr, row)) + "\n")
        return p
    metas = []
    for did, d in zip(ids, demos, strict=True):
        m = {**d.meta, "demo_id": did}
        try:
            json.dumps(m)
        except (TypeError, ValueError) as e:
            raise ValueError(f"demonstration {did!r}: meta is not JSON-serialisable: {e}") from e
        metas.append(m)
    header = json.dumps({"format": DEMO_FORMAT, "schema_version": DEMO_SCHEMA_VERSION, "demos": metas})
    if suffix == ".npz":
        arrays: dict[str, np.ndarray] = {"header": np.array(header)}
        for i, d in enumerate(demos):
            arrays[f"d{i}_t"], arrays[f"d{i}_force"], arrays[f"d{i}_velocity"] = d.t, d.force, d.velocity
        with atomic_path(p) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
        return p
    if suffix in (".h5", ".hdf5"):
        import h5py

        with atomic_path(p) as tmp, h5py.File(tmp, "w") as f:
            f.attrs["header"] = header
            for i, d in enumerate(demos):
                g = f.create_group(f"demo_{i:05d}")
                g.create_dataset("t", data=d.t)
                g.create_dataset("force", data=d.force)
                g.create_dataset("velocity", data=d.velocity)
        return p
    raise ValueError(f"{p}: unknown demonstrations format '{p.suffix}' (use .csv, .npz or .h5)")

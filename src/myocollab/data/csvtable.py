"""Table-level reading of numeric CSV files, with errors that name line and column.

Used by every CSV reader (recordings, demonstrations, the shared real datasets) so that the
same problems get the same messages:

* empty file, header only (no data rows);
* duplicate column names; required columns missing; columns not asked for (``extra``, reported
  back to the caller who decides whether that is a warning or an error);
* a row with the wrong number of fields; the last line cut off mid-row (truncated file);
* a cell that is not a number (names the line and column). ``nan``/``inf`` cells parse here and
  are rejected later by :func:`myocollab.data.validate.check_finite`.

Files are read as UTF-8 with an optional BOM; line endings ``\\n`` or ``\\r\\n``. Fields are
separated by ``,`` and not quoted (the contract never needs quotes).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from myocollab.data.validate import RecordingError


@dataclass(frozen=True, eq=False)
class CsvTable:
    """Header and data rows of a CSV file.

    Attributes
    ----------
    path : str
        Source file.
    header : tuple of str
        Column names (stripped of surrounding spaces).
    lines : list of str
        Data lines (header excluded), each with ``len(header)`` fields.
    values : ndarray, shape (n_rows, n_columns), or None
        All cells as float64 when every cell is numeric (the fast path); None otherwise, then
        :meth:`numeric` converts the requested columns cell by cell and names the first bad one.
    header_lines : int
        Lines before the first data row (1), so data row ``r`` (1-based) is line ``r + 1``.
    """

    path: str
    header: tuple[str, ...]
    lines: list[str]
    values: np.ndarray | None = None
    header_lines: int = 1
    _rows: list[list[str]] = field(default_factory=list, repr=False)

    @property
    def n_rows(self) -> int:
        return len(self.lines)

    @property
    def rows(self) -> list[list[str]]:
        """Data rows split into stripped text fields (computed on first use)."""
        if not self._rows and self.lines:
            self._rows.extend([f.strip() for f in line.split(",")] for line in self.lines)
        return self._rows

    def index(self, column: str) -> int:
        """Position of ``column`` (must exist)."""
        return self.header.index(column)

    def require(self, columns: Sequence[str], *, hint: str = "") -> list[str]:
        """Error if any of ``columns`` is missing; return the header columns not in ``columns``."""
        missing = [c for c in columns if c not in self.header]
        if missing:
            raise RecordingError(
                self.path,
                f"missing column(s) {', '.join(repr(c) for c in missing)}; the file has "
                f"{', '.join(self.header)}{hint}",
                column=missing[0],
            )
        wanted = set(columns)
        return [c for c in self.header if c not in wanted]

    def text_column(self, column: str) -> list[str]:
        """Raw text of one column."""
        j = self.index(column)
        return [r[j] for r in self.rows]

    def numeric(self, columns: Sequence[str]) -> np.ndarray:
        """Columns as float64, shape (n_rows, len(columns)).

        Raises
        ------
        RecordingError
            At the first cell that is not a number, naming its line and column.
        """
        idx = [self.index(c) for c in columns]
        if self.values is not None:
            return np.ascontiguousarray(self.values[:, idx])
        n = self.n_rows
        out = np.empty((n, len(idx)), dtype=np.float64)
        if n == 0:
            return out
        rows = self.rows
        for k, j in enumerate(idx):
            col = [r[j] for r in rows]
            try:
                out[:, k] = np.asarray(col, dtype=np.float64)
            except ValueError:
                for i, cell in enumerate(col):
                    try:
                        float(cell)
                    except ValueError:
                        shown = cell if len(cell) <= 40 else cell[:37] + "..."
                        raise RecordingError(
                            self.path,
                            f"cell {shown!r} is not a number" + (" (empty cell)" if not cell.strip() else ""),
                            column=columns[k],
                            row=i + 1,
                            line=i + 1 + self.header_lines,
                        ) from None
                raise  # pragma: no cover - numpy and float() disagree
        return out


def _fast_values(data: list[str], width: int) -> np.ndarray | None:
    """All cells as floats through numpy's C parser, or None when any cell is not plain numeric."""
    try:
        values = np.loadtxt(data, delimiter=",", ndmin=2, dtype=np.float64, comments=None)
    except ValueError:
        return None
    if values.shape != (len(data), width):
        return None
    return values


def read_csv_table(path: str | Path) -> CsvTable:
    """Read header and rows of ``path`` and check the table's shape.

    Raises
    ------
    RecordingError
        Missing/unreadable file, empty file, no data rows, duplicate or empty column names,
        a row with the wrong number of fields, or a truncated last line.
    """
    p = Path(path)
    src = str(p)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise RecordingError(src, f"cannot read file: {e.strerror or e}") from e
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise RecordingError(src, f"not a UTF-8 text file (byte {e.start}); is this really a CSV?") from e
    if not text.strip():
        raise RecordingError(src, "empty file (no header, no data)")
    ends_with_newline = text.endswith("\n") or text.endswith("\r")
    lines = text.splitlines()
    # drop trailing blank lines (but remember where the data ends)
    while lines and not lines[-1].strip():
        lines.pop()
    header = tuple(h.strip() for h in lines[0].split(","))
    if len(header) == 1:
        for sep, name in ((";", "semicolons"), ("\t", "tabs")):
            if sep in lines[0]:
                raise RecordingError(src, f"the header is separated by {name}; CSV files here use ',' "
                                          f"(and '.' as the decimal point)", line=1)
    if any(not h for h in header):
        j = next(i for i, h in enumerate(header) if not h)
        raise RecordingError(src, f"empty column name at position {j + 1} of the header", line=1)
    dups = sorted({h for h in header if header.count(h) > 1})
    if dups:
        raise RecordingError(src, f"duplicate column name(s) {', '.join(repr(d) for d in dups)} in the header",
                             column=dups[0], line=1)
    if len(lines) < 2:
        raise RecordingError(src, "header only: the file has no data rows")
    width = len(header)
    data = lines[1:]
    fast = _fast_values(data, width)
    if fast is not None:
        return CsvTable(path=src, header=header, lines=data, values=fast)
    last = len(lines) - 1
    for i, line in enumerate(data, start=1):
        fields = line.count(",") + 1
        if fields != width:
            fields_list = line.split(",")
            if not line.strip():
                raise RecordingError(src, "blank line inside the data", row=i, line=i + 1)
            truncated = i == last and not ends_with_newline and len(fields_list) < width
            if truncated:
                raise RecordingError(
                    src,
                    f"truncated file: the last line stops after {len(fields_list)} of {width} fields "
                    f"(was the recording interrupted?)",
                    row=i, line=i + 1, column=header[len(fields_list) - 1],
                )
            raise RecordingError(src, f"row has {fields} fields, the header has {width}", row=i, line=i + 1)
    return CsvTable(path=src, header=header, lines=data)

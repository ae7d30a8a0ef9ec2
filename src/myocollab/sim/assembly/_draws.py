"""Read-ahead of a generator's standard-normal 3-vectors, kept in a flat buffer for compiled code.

``Generator.standard_normal(out=block)`` with a ``(rows, 3)`` block fills it with the numbers that
``rows`` calls of ``standard_normal(3)`` would return, in the same order (each value is one
ziggurat draw from the bit stream; there is no cached second value), so reading them a block
ahead changes nothing as long as nobody else draws from that generator meanwhile (tested in
``tests/sim_assembly``).

The draws live in a region of a caller's float64 buffer, ``buf[at : at + 2 + 3 * rows]``: the
index of the next unread row, the number of rows, then the block. Compiled code takes a draw with
:func:`take_draw` (one buffer argument instead of one per draw) and the caller refills the block
(:meth:`NormalDraws.refill`) when :func:`take_draw` reports it used up.
"""

from __future__ import annotations

import numpy as np

from myocollab.jit import kernel

__all__ = ["DRAW_ROWS", "NormalDraws", "draws_size", "take_draw"]

#: Rows read ahead per refill.
DRAW_ROWS = 64


def draws_size(rows: int = DRAW_ROWS) -> int:
    """Length of the buffer region that holds ``rows`` draws (index, row count, block)."""
    return 2 + 3 * rows


@kernel
def take_draw(buf: np.ndarray, at: int) -> int:  # pragma: no cover - compiled by numba (tested through NormalDraws)
    """Offset in ``buf`` of the next unread draw (3 values) of the region at ``at``; advances the
    index. The caller refills the block when ``buf[at] == buf[at + 1]`` (all rows read): a region
    is never left used up between calls (an exception here means a caller broke that)."""
    i = int(buf[at])
    if i >= int(buf[at + 1]):
        raise RuntimeError("take_draw: the draws are used up; the caller must refill them")
    buf[at] = i + 1
    return at + 2 + 3 * i


class NormalDraws:
    """Standard-normal (3,) draws of ``rng`` in the region ``buf[at : at + draws_size(rows)]``.

    Parameters
    ----------
    buf : ndarray, float64, 1-D
        The buffer holding the region (written in place).
    at : int
        Start of the region.
    rng : numpy.random.Generator
        The generator; the block is filled at once, and only this object may draw from it.
    rows : int
        Draws per refill (>= 1).
    """

    __slots__ = ("rng", "_buf", "_at", "_index", "_block", "_rows")

    def __init__(self, buf: np.ndarray, at: int, rng: np.random.Generator, rows: int = DRAW_ROWS) -> None:
        if rows < 1:
            raise ValueError(f"NormalDraws.rows must be >= 1, got {rows}")
        self._buf, self._at, self._rows = buf, int(at), int(rows)
        self._bind_views()
        self._index[1] = rows
        self.start(rng)

    def _bind_views(self) -> None:
        at, rows = self._at, self._rows
        self._index = self._buf[at : at + 2]
        self._block = self._buf[at + 2 : at + draws_size(rows)].reshape(rows, 3)

    def __getstate__(self) -> tuple[np.ndarray, int, int, np.random.Generator]:
        return self._buf, self._at, self._rows, self.rng

    def __setstate__(self, state: tuple[np.ndarray, int, int, np.random.Generator]) -> None:
        """Unpickled or deep-copied (with its buffer's owner): bound to the copied buffer."""
        self._buf, self._at, self._rows, self.rng = state
        self._bind_views()

    def start(self, rng: np.random.Generator) -> None:
        """Draw from ``rng`` from now on (the block is filled at once; only this object may draw from it)."""
        self.rng = rng
        self.refill()

    def refill(self) -> None:
        """Fill the block with the generator's next ``rows`` draws."""
        self.rng.standard_normal(out=self._block)
        self._index[0] = 0.0

    def used_up(self) -> bool:
        """Whether every row of the block has been read (refill before the next draw)."""
        return bool(self._index[0] == self._rows)

    def next(self) -> np.ndarray:
        """The next draw, shape (3,) (the region is refilled at once when this was its last row)."""
        i = int(self._index[0])
        row = self._block[i]
        if i + 1 == self._rows:
            row = row.copy()
            self.refill()
        else:
            self._index[0] = i + 1
        return row

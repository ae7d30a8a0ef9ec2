"""Read-ahead of a generator's standard-normal 3-vectors (one call per block, not per cycle).

``Generator.standard_normal((n, 3))`` returns the numbers that ``n`` calls of
``standard_normal(3)`` would return, in the same order (each value is one ziggurat draw from the
bit stream; there is no cached second value), so reading them a block ahead changes nothing as
long as nobody else draws from that generator meanwhile (tested in ``tests/sim_assembly``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NormalDraws"]


class NormalDraws:
    """Standard-normal (3,) draws of ``rng``, ``rows`` at a time.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator; only this object may draw from it while it is in use.
    rows : int
        Draws fetched per refill (>= 1).
    """

    __slots__ = ("rng", "_block", "_i", "_rows")

    def __init__(self, rng: np.random.Generator, rows: int = 64) -> None:
        if rows < 1:
            raise ValueError(f"NormalDraws.rows must be >= 1, got {rows}")
        self.rng = rng
        self._rows = int(rows)
        self._block = np.empty((0, 3))
        self._i = self._rows  # empty: the first draw fetches a block

    def next(self) -> np.ndarray:
        """The next draw, shape (3,) (a row of the block: read it before the next call)."""
        i = self._i
        if i == self._rows:
            self._block = self.rng.standard_normal((self._rows, 3))
            i = 0
        self._i = i + 1
        return self._block[i]

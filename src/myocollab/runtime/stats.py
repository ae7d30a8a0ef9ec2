"""Fixed-memory latency histograms for the online loop (flat memory over any run length)."""

from __future__ import annotations

import math

import numpy as np


class LatencyHistogram:
    """Log-spaced histogram of durations from 1 us to 10 s (48 bins per decade, ~5 % wide).

    Memory does not grow with the number of samples; percentiles are read from the bin
    edges (upper edge of the bin holding the quantile, so they err on the slow side), and the
    exact minimum, maximum and mean are tracked.
    """

    LO_S = 1e-6
    HI_S = 10.0
    PER_DECADE = 48

    def __init__(self) -> None:
        n_dec = np.log10(self.HI_S / self.LO_S)
        self.edges_s = self.LO_S * 10.0 ** (np.arange(int(n_dec * self.PER_DECADE) + 1) / self.PER_DECADE)
        self._counts = [0] * (self.edges_s.shape[0] + 1)  # a list: += 1 on an int is ~10x cheaper
        self._edges = self.edges_s.tolist()  # Python floats: indexing them costs ~20 ns, numpy's ~100 ns
        self.n = 0
        self.total_s = 0.0
        self.max_s = 0.0
        self.min_s = np.inf

    def add(self, dt_s: float) -> None:
        """Count one duration (s); negative values count as 0."""
        dt = float(dt_s)
        if not dt > 0.0:
            dt = 0.0
        self._counts[self._bin(dt)] += 1
        self.n += 1
        self.total_s += dt
        if dt > self.max_s:
            self.max_s = dt
        if dt < self.min_s:
            self.min_s = dt

    @property
    def counts(self) -> np.ndarray:
        """Samples per bin, shape (len(edges_s) + 1,): bin ``i`` holds ``edges_s[i-1] < dt <= edges_s[i]``."""
        return np.asarray(self._counts, dtype=np.int64)

    def _bin(self, dt: float) -> int:
        """``np.searchsorted(edges_s, dt, side="left")`` (the number of edges below ``dt``), from a
        logarithm and an exact correction against the stored edges (tested equal)."""
        edges = self._edges
        n = len(edges)
        if not dt > edges[0]:  # also NaN, which searchsorted sorts last: handled below
            return 0 if dt == dt else n
        if dt > edges[-1]:
            return n
        k = int(math.log10(dt / self.LO_S) * self.PER_DECADE)
        k = min(max(k, 1), n - 1)
        while k < n and edges[k] < dt:
            k += 1
        while k > 0 and edges[k - 1] >= dt:
            k -= 1
        return k

    def percentile(self, q: float) -> float:
        """Approximate ``q``-th percentile (0..100), s; NaN when empty."""
        if self.n == 0:
            return float("nan")
        rank = q / 100.0 * self.n
        idx = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1e-12), side="left"))
        if idx >= self.edges_s.shape[0]:
            return self.max_s
        return float(min(self.edges_s[idx], self.max_s))

    @property
    def mean_s(self) -> float:
        return self.total_s / self.n if self.n else float("nan")

    def summary_ms(self) -> dict[str, float]:
        """``{"n", "mean", "p50", "p99", "max"}`` in ms (n is a count)."""
        return {
            "n": float(self.n),
            "mean": self.mean_s * 1e3,
            "p50": self.percentile(50) * 1e3,
            "p99": self.percentile(99) * 1e3,
            "max": self.max_s * 1e3,
        }

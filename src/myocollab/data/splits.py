"""Chronological train / validation / test splits with a guard gap.

EMG-to-force data are time series: shuffling samples before splitting leaks the future into
training. :func:`chronological_split` cuts one recording into three consecutive blocks and
drops ``gap`` samples at each boundary, so a model window of up to ``gap + 1`` samples never
holds samples of two splits.
"""

from __future__ import annotations

from collections.abc import Sequence


def chronological_split(
    n_samples: int,
    fractions: Sequence[float] = (0.7, 0.15, 0.15),
    gap: int = 0,
) -> tuple[slice, slice, slice]:
    """Consecutive train, validation and test slices of ``range(n_samples)``.

    The boundaries are ``a = round(f_train * n)`` and ``b = round((f_train + f_val) * n)``;
    train is ``[0, a)``, validation ``[a + gap, b)``, test ``[b + gap, n)``, i.e. the ``gap``
    samples after each boundary are dropped (a split with fraction 0 is empty and only one
    boundary then exists).

    Parameters
    ----------
    n_samples : int
        Length of the series, >= 1.
    fractions : sequence of 3 floats
        Shares of train, validation and test; each >= 0, summing to 1, train > 0.
    gap : int
        Samples dropped after each boundary, >= 0. Use at least the model's window length
        minus one (plus its prediction horizon).

    Returns
    -------
    tuple of slice
        ``(train, val, test)``; each ``slice(start, stop)`` with ``start <= stop``.

    Raises
    ------
    ValueError
        Bad fractions or gap, or a split with a positive fraction that ends up empty.
    """
    if len(fractions) != 3:
        raise ValueError(f"fractions must have 3 entries (train, val, test), got {len(fractions)}")
    f_tr, f_va, f_te = (float(f) for f in fractions)
    if min(f_tr, f_va, f_te) < 0:
        raise ValueError(f"fractions must be >= 0, got {tuple(fractions)}")
    if abs(f_tr + f_va + f_te - 1.0) > 1e-9:
        raise ValueError(f"fractions must sum to 1, got {tuple(fractions)} (sum {f_tr + f_va + f_te:g})")
    if f_tr <= 0:
        raise ValueError("the train fraction must be > 0")
    if int(n_samples) != n_samples or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples}")
    if int(gap) != gap or gap < 0:
        raise ValueError(f"gap must be a non-negative integer, got {gap}")
    n, g = int(n_samples), int(gap)
    a = int(round(f_tr * n))
    b = a if f_va == 0 else int(round((f_tr + f_va) * n))
    if f_te == 0:
        b = n
    train = slice(0, a)
    val = slice(min(a + g, b), b) if f_va > 0 else slice(a, a)
    test = slice(min(b + g, n), n) if f_te > 0 else slice(n, n)
    for name, f, s in (("train", f_tr, train), ("val", f_va, val), ("test", f_te, test)):
        if f > 0 and s.stop - s.start <= 0:
            raise ValueError(
                f"{name} split is empty for n_samples={n}, fractions={tuple(fractions)}, gap={g}; "
                f"use a longer recording or a smaller gap"
            )
    return train, val, test

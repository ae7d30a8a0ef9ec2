"""Per-axis error statistics of a force estimate (the columns of Tables 2-3 and more)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Keys of each axis' entry, in table order.
METRIC_KEYS: tuple[str, ...] = ("median_error", "mean_error", "max_error", "rmse", "r2", "nrmse")


def axis_metrics(
    y_true: np.ndarray, y_pred: np.ndarray, names: Sequence[str] | None = None
) -> dict[str, dict[str, float]]:
    """Error statistics per force axis.

    Parameters
    ----------
    y_true, y_pred : ndarray, shape (n, K) or (n,), N
    names : sequence of str, optional
        Axis names (default ``x, y, z`` for K = 3, else ``axis1..``).

    Returns
    -------
    dict
        ``{name: {"median_error", "mean_error", "max_error" (of |error|, N), "rmse" (N),
        "r2" (1 - SSE/SST), "nrmse" (rmse / (max - min of y_true))}}``. ``r2`` and ``nrmse`` are
        NaN for a constant ``y_true``.
    """
    yt = np.asarray(y_true, dtype=np.float64)
    yp = np.asarray(y_pred, dtype=np.float64)
    if yt.ndim == 1:
        yt = yt[:, None]
    if yp.ndim == 1:
        yp = yp[:, None]
    if yt.shape != yp.shape:
        raise ValueError(f"y_true {yt.shape} and y_pred {yp.shape} differ in shape")
    if yt.shape[0] == 0:
        raise ValueError("no samples to evaluate")
    if not (np.all(np.isfinite(yt)) and np.all(np.isfinite(yp))):
        raise ValueError("y_true and y_pred must be finite")
    k = yt.shape[1]
    if names is None:
        names = ("x", "y", "z") if k == 3 else tuple(f"axis{i + 1}" for i in range(k))
    if len(names) != k:
        raise ValueError(f"{len(names)} names for {k} axes")
    out: dict[str, dict[str, float]] = {}
    for i, name in enumerate(names):
        err = yp[:, i] - yt[:, i]
        ae = np.abs(err)
        rmse = float(np.sqrt(np.mean(err**2)))
        sst = float(np.sum((yt[:, i] - yt[:, i].mean()) ** 2))
        rng = float(yt[:, i].max() - yt[:, i].min())
        out[str(name)] = {
            "median_error": float(np.median(ae)),
            "mean_error": float(np.mean(ae)),
            "max_error": float(np.max(ae)),
            "rmse": rmse,
            "r2": float(1.0 - np.sum(err**2) / sst) if sst > 0 else float("nan"),
            "nrmse": rmse / rng if rng > 0 else float("nan"),
        }
    return out


def axis_labels(force_names: Sequence[str]) -> tuple[str, ...]:
    """Short axis labels: ``fx, fy, fz`` -> ``x, y, z``; other names unchanged."""
    if tuple(force_names) == ("fx", "fy", "fz"):
        return ("x", "y", "z")
    return tuple(force_names)

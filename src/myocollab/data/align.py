"""Multi-rate alignment: put a stream sampled on one clock onto another clock.

:func:`align_to_clock` is the one function every reader uses for this (XDF streams at
different rates, the 200 Hz elbow angle next to 2 kHz EMG, ...).

* Up-sampling or equal rates (target period <= source period): linear interpolation between
  the two neighbouring source samples.
* Down-sampling (target period > source period): the source is first low-passed with a
  zero-phase Butterworth filter (``sosfiltfilt``, order 8 overall after the forward-backward
  pass, cut-off ``cutoff_ratio`` x the target Nyquist frequency), then linearly interpolated. Zero
  phase is acceptable here because this is offline import, not the online path.
* Edges: a target time outside ``[t_src[0], t_src[-1]]`` by more than ``edge_tol`` source
  periods raises ``ValueError``; within that tolerance the end sample is held. Readers crop the
  target clock to the overlap with :func:`overlap` first, so nothing is invented.

The source rate for the filter design is ``1 / median(diff(t_src))``; a jittery source is
treated as uniform at that rate for filtering (interpolation uses the true time stamps).
"""

from __future__ import annotations

import numpy as np
from scipy import signal


def _median_dt(t: np.ndarray, name: str) -> float:
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"{name} must be 1-D with at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} contains NaN or inf")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        raise ValueError(f"{name} must be strictly increasing (sample {i}: {t[i - 1]!r} -> {t[i]!r})")
    return float(np.median(dt))


def overlap(*clocks: np.ndarray) -> tuple[float, float]:
    """Common time span ``(start, stop)`` of several clocks (each 1-D, increasing), s.

    Raises ``ValueError`` when they do not overlap.
    """
    start = max(float(c[0]) for c in clocks)
    stop = min(float(c[-1]) for c in clocks)
    if not stop > start:
        raise ValueError(f"the streams do not overlap in time (common span {start:.6g}..{stop:.6g} s)")
    return start, stop


def lowpass_zero_phase(x: np.ndarray, fs_hz: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` (n,) or (n, k) along axis 0.

    ``order`` is the design order (the forward-backward pass doubles it). Short signals use a
    shorter edge padding; a single sample is returned unchanged.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return x.copy()
    wn = cutoff_hz / (fs_hz / 2.0)
    if wn >= 1.0:
        return x.copy()
    sos = signal.butter(order, wn, btype="low", output="sos")
    padlen = min(3 * (2 * len(sos) + 1), n - 1)
    return np.asarray(signal.sosfiltfilt(sos, x, axis=0, padlen=padlen))


def align_to_clock(
    t_src: np.ndarray,
    x_src: np.ndarray,
    t_target: np.ndarray,
    *,
    cutoff_ratio: float = 0.8,
    edge_tol: float = 0.5,
) -> np.ndarray:
    """Resample ``x_src`` from clock ``t_src`` onto clock ``t_target``.

    Parameters
    ----------
    t_src : ndarray, shape (n,), s
        Source time stamps, strictly increasing.
    x_src : ndarray, shape (n,) or (n, k)
        Source samples (any unit; returned in the same unit).
    t_target : ndarray, shape (m,), s
        Target time stamps, strictly increasing.
    cutoff_ratio : float
        Anti-alias cut-off as a fraction of the target Nyquist frequency, in (0, 1].
    edge_tol : float
        How far (in source periods) target times may lie outside the source span; those samples
        hold the end value. Farther out is an error.

    Returns
    -------
    ndarray, shape (m,) or (m, k)
        ``x_src`` on the target clock, float64.

    Raises
    ------
    ValueError
        Non-increasing or non-finite clocks, NaN/inf in ``x_src``, shape mismatch, or target
        times outside the source span (beyond ``edge_tol``).
    """
    t_src = np.asarray(t_src, dtype=np.float64)
    t_target = np.asarray(t_target, dtype=np.float64)
    x = np.asarray(x_src, dtype=np.float64)
    squeeze = x.ndim == 1
    if squeeze:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] != t_src.shape[0]:
        raise ValueError(f"x_src must have shape ({t_src.shape[0]},) or ({t_src.shape[0]}, k), got {np.shape(x_src)}")
    if not 0 < cutoff_ratio <= 1:
        raise ValueError(f"cutoff_ratio must be in (0, 1], got {cutoff_ratio}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x_src contains NaN or inf; clean the stream before aligning it")
    dt_src = _median_dt(t_src, "t_src")
    if t_target.ndim != 1 or t_target.shape[0] == 0:
        raise ValueError(f"t_target must be 1-D and non-empty, got shape {t_target.shape}")
    if t_target.shape[0] >= 2:
        dt_tgt = _median_dt(t_target, "t_target")
    else:
        if not np.all(np.isfinite(t_target)):
            raise ValueError("t_target contains NaN or inf")
        dt_tgt = dt_src
    tol = edge_tol * dt_src
    if t_target[0] < t_src[0] - tol or t_target[-1] > t_src[-1] + tol:
        raise ValueError(
            f"target clock {t_target[0]:.6g}..{t_target[-1]:.6g} s reaches outside the source "
            f"{t_src[0]:.6g}..{t_src[-1]:.6g} s; crop the target to the overlap first"
        )
    if t_target.shape == t_src.shape and np.array_equal(t_target, t_src):
        out = x.copy()
        return out[:, 0] if squeeze else out
    if dt_tgt > dt_src * (1.0 + 1e-9):
        # down-sampling: anti-alias first
        x = lowpass_zero_phase(x, 1.0 / dt_src, cutoff_ratio * 0.5 / dt_tgt)
    out = np.empty((t_target.shape[0], x.shape[1]), dtype=np.float64)
    for k in range(x.shape[1]):
        out[:, k] = np.interp(t_target, t_src, x[:, k])  # holds end values outside the span
    return out[:, 0] if squeeze else out

"""EMG amplitude features (paper Sec. 2.1.2, Eq. 1-2), in batch and streaming form.

The chain is ``denoise (optional) -> moving RMS (Eq. 1) -> first-order low-pass (Eq. 2)``,
all causal, followed by :func:`decimate` to the model rate. The math exists in two forms:

* whole-array stage functions (:func:`moving_rms`, :func:`lowpass`, :meth:`Denoiser.apply`),
  each checked against hand-computed cases, and
* a streaming form with carried state (:class:`StreamingFeatures`, used online), which equals
  the composed stage functions to 1e-9 for any chunking (tested with hypothesis).

:func:`extract_features` (training, offline evaluation) feeds a whole recording through the
streaming form in cache-sized blocks, which is faster than whole-array passes; it equals the
composed stage functions to 1e-11 (tested).

Initial conditions, shared by both forms (so a stream started at sample 0 reproduces the
batch result exactly):

* **RMS history** is zero-padded: for ``i < N - 1`` the sum of Eq. 1 runs over the
  ``i + 1`` samples available and is still divided by ``N``. The first ``N - 1`` outputs are
  therefore biased low by the factor ``sqrt((i + 1) / N)``.
* **Low-pass state** is ``E_LPF[-1] = y0`` (default 0). With zeta = 0.00628 the time constant
  is ``1 / zeta ~= 159`` samples (0.16 s at 1 kHz), so the first ~0.5 s rise from 0.
* **Denoiser state** is the steady state of the filter cascade for a constant input equal
  to the first sample (``scipy.signal.sosfilt_zi * x[0]``), so a DC offset in the raw EMG
  does not produce a start-up transient.

Nothing here reads files; shapes are ``(n_samples, n_channels)`` throughout, EMG in mV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import signal as _sig

from myocollab.config import FeatureConfig
from myocollab.jit import kernel

__all__ = [
    "Denoiser",
    "StreamingDecimator",
    "StreamingFeatures",
    "alias_gain",
    "decimate",
    "extract_decimated",
    "extract_features",
    "lowpass",
    "lowpass_gain",
    "moving_rms",
]

#: Rows per block of the blocked cumulative sum in :func:`moving_rms` (bounds round-off).
_RMS_BLOCK = 1024
#: The fused streaming kernel recomputes its window sums every this many samples (rounded up to
#: a multiple of the window); between recomputations the compensated running sum is exact to
#: ~1e-16 relative, so this only bounds the second-order residue.
_RECOMPUTE_EVERY = 1024
#: Window sums below this fraction of the local block energy are recomputed directly.
_RECOMPUTE_REL = 1e-3
#: Fraction of the Nyquist frequency at or above which a filter corner is dropped.
_NYQ_FRACTION = 0.95


# ----------------------------------------------------------------------------- fast kernels
# scipy's public ``lfilter``/``sosfilt`` spend ~10-90 us per call validating arguments, which
# dominates a 50-sample online chunk. The streaming path therefore calls the same compiled
# kernels that the public functions call, after a self-check at import time that they give
# bit-identical results; if the private names are missing or disagree (another scipy), the
# public functions are used instead. The batch path always uses the public functions.
def _public_lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y, zf = _sig.lfilter(b, a, x, axis=0, zi=zi)
    return np.asarray(y), np.asarray(zf)


def _public_sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # zi layout here: (C, n_sections, 2), the compiled kernel's; scipy's for axis=0 is (n_sections, 2, C)
    y, zf = _sig.sosfilt(sos, x, axis=0, zi=np.moveaxis(zi, 0, 2))
    return np.asarray(y), np.ascontiguousarray(np.moveaxis(np.asarray(zf), 2, 0))


def _make_fast_kernels() -> tuple[Any, Any, bool]:
    try:
        from scipy.signal import _sigtools  # type: ignore[attr-defined]
        from scipy.signal._sosfilt import _sosfilt  # type: ignore[import-not-found]
    except Exception:  # pragma: no cover - depends on the scipy build
        return _public_lfilter, _public_sosfilt, False

    def fast_lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y, zf = _sigtools._linear_filter(b, a, x, 0, zi)
        return y, zf

    def fast_sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xt = np.array(x.T, dtype=np.float64, order="C")  # (C, m), modified in place
        z = zi.copy()  # (C, n_sections, 2) C-contiguous; a copy because _sosfilt works in place
        _sosfilt(sos, xt, z)
        return xt.T, z

    try:
        rng = np.random.default_rng(0)
        x = rng.standard_normal((37, 3))
        b, a = np.array([0.1]), np.array([1.0, -0.9])
        zi = rng.standard_normal((1, 3))
        ok = all(np.array_equal(p, q) for p, q in zip(fast_lfilter(b, a, x, zi), _public_lfilter(b, a, x, zi), strict=True))
        sos = np.asarray(_sig.butter(2, [0.1, 0.4], "bandpass", output="sos"))
        zs = rng.standard_normal((3, sos.shape[0], 2))
        ok = ok and all(
            np.array_equal(p, q) for p, q in zip(fast_sosfilt(sos, x, zs), _public_sosfilt(sos, x, zs), strict=True)
        )
    except Exception:  # pragma: no cover - depends on the scipy build
        ok = False
    if not ok:  # pragma: no cover - depends on the scipy build
        return _public_lfilter, _public_sosfilt, False
    return fast_lfilter, fast_sosfilt, True


_lfilter_kernel, _sosfilt_kernel, FAST_KERNELS = _make_fast_kernels()


# ----------------------------------------------------------------------------- validation
def _as_2d(x: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (n_samples, n_channels), got {np.shape(x)}")
    return arr


# ----------------------------------------------------------------------------- Eq. 1
def moving_rms(x: np.ndarray, window: int) -> np.ndarray:
    """Causal moving root mean square, Eq. 1.

    ``E_RMS[i] = sqrt( (1/N) * sum_{m=i-N+1}^{i} E_raw[m]^2 )`` with ``N = window``.

    Parameters
    ----------
    x : ndarray, shape (n, C) or (n,), mV
        Denoised EMG.
    window : int
        N, the window length in samples (>= 1).

    Returns
    -------
    ndarray, shape (n, C), mV
        The moving RMS. History before the first sample is taken as zero: for ``i < N - 1``
        the sum runs over the ``i + 1`` available samples and is still divided by ``N``.

    Notes
    -----
    Computed from cumulative sums of ``x**2`` taken block-wise (blocks of 1024 rows), so
    the round-off of each window sum is bounded by the energy of two blocks rather than of
    the whole recording (a plain global cumsum loses relative precision in quiet passages
    after loud ones); windows far quieter than their block are summed directly. The result
    agrees with the direct definition to ~1e-12 relative and is never negative (a window sum
    below the threshold, which includes any negative round-off, is recomputed).
    """
    window = int(window)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    arr = _as_2d(x, "x")
    n, c = arr.shape
    if n == 0:
        return np.zeros((0, c))
    out = _window_sums(arr, window)  # >= 0: negative round-off is always recomputed
    out *= 1.0 / window
    np.sqrt(out, out=out)
    return out


def _window_sums(x: np.ndarray, window: int, block: int = _RMS_BLOCK) -> np.ndarray:
    """Causal zero-padded sums of the squares of the last ``window`` rows of ``x`` (n, C).

    Block-local cumulative sums make each window sum a difference of two partial sums of
    one block; its round-off is ~1e-14 of the energy of (at most) two blocks. Windows whose
    sum is below ``_RECOMPUTE_REL`` of that energy (a quiet passage right after a loud one,
    where the relative error could exceed ~1e-10) are summed again directly; this includes
    every negative round-off, so the result is >= 0 for finite input.
    """
    n, c = x.shape
    sq = np.square(x)  # a fresh array: the cumulative sums are taken in place
    if n <= block:  # one block: the same arithmetic, fewer steps
        cs = np.add.accumulate(sq, axis=0, out=sq)
        out1 = cs.copy()
        if n > window:
            tail = out1[window:]
            np.subtract(cs[window:], cs[:-window], out=tail)
            if tail.min() < _RECOMPUTE_REL * cs[-1].max():  # cheap pre-check, exact test below
                bad = tail < _RECOMPUTE_REL * cs[-1]
                if bad.any():
                    _recompute(out1, x, window, np.flatnonzero(bad) + window * c)
        return out1
    w = window
    b = max(block, w)
    nbf, rem = divmod(n, b)
    full = nbf * b
    loc = sq  # block-local cumulative sums, then window sums, all in place
    blk = loc[:full].reshape(nbf, b, c)
    np.add.accumulate(blk, axis=1, out=blk)
    if rem:
        np.add.accumulate(loc[full:], axis=0, out=loc[full:])
    ends = np.arange(b - 1, full, b)
    if rem:
        ends = np.append(ends, n - 1)
    energy = loc[ends]  # (n_blocks, C) block energies, a copy
    starts = np.arange(b, n, b)  # first row of every block after the first
    # the first w rows of each later block also need the previous block's tail; take it now,
    # before the in-place differencing overwrites the previous block
    head = starts[:, None] + np.arange(w)[None, :]  # (n_blocks - 1, w) rows to correct
    tails = energy[:-1, None, :] - loc[head - w]
    _diff_in_place(blk, w)
    if rem > w:
        _diff_in_place(loc[full:][None], w)
    keep = head < n  # a short last block has fewer than w rows
    loc[head[keep]] += tails[keep]
    thr = energy.copy()
    thr[1:] += energy[:-1]
    thr *= _RECOMPUTE_REL
    flagged = np.empty((n, c), dtype=bool)
    np.less(blk, thr[:nbf, None, :], out=flagged[:full].reshape(nbf, b, c))
    if rem:
        np.less(loc[full:], thr[-1], out=flagged[full:])
    flagged[: min(w, n)] = False  # plain prefix sums of the first block: no cancellation there
    if flagged.any():
        _recompute(loc, x, w, np.flatnonzero(flagged))
    return loc


def _diff_in_place(blocks: np.ndarray, w: int) -> None:
    """``blocks[:, j] -= blocks[:, j - w]`` for every ``j >= w`` (axis 1), without a full copy."""
    b = blocks.shape[1]
    if w < 16:
        tmp = blocks[:, : b - w].copy()
        blocks[:, w:] -= tmp
        return
    e = b
    while e > w:  # from the end backwards, so every read row is still a cumulative sum
        st = max(w, e - w)
        blocks[:, st:e] -= blocks[:, st - w : e - w]
        e = st


def _recompute(out: np.ndarray, x: np.ndarray, window: int, flat: np.ndarray) -> None:
    """Direct sums of squares for the flat indices ``flat`` of ``out`` (n, C), in bounded batches."""
    c = x.shape[1]
    padded = np.concatenate([np.zeros((window - 1, c)), x], axis=0)
    view = sliding_window_view(padded, window, axis=0)  # (n, C, window): window ending at row i
    for start in range(0, flat.shape[0], 65536):
        part = flat[start : start + 65536]
        rows, cols = np.divmod(part, c)
        out[rows, cols] = np.square(view[rows, cols]).sum(axis=-1)


# ----------------------------------------------------------------------------- Eq. 2
def _lpf_coeffs(zeta: float) -> tuple[np.ndarray, np.ndarray]:
    if not 0.0 < zeta <= 1.0:
        raise ValueError(f"zeta must be in (0, 1], got {zeta}")
    return np.array([zeta]), np.array([1.0, zeta - 1.0])


def lowpass(x: np.ndarray, zeta: float, y0: float | np.ndarray = 0.0) -> np.ndarray:
    """First-order discrete low-pass, Eq. 2: ``y[n] = zeta*x[n] + (1 - zeta)*y[n-1]``.

    Parameters
    ----------
    x : ndarray, shape (n, C) or (n,)
        Input (the moving RMS, mV).
    zeta : float
        Weight in (0, 1] (paper: 0.00628; zeta = 1 passes the input through).
    y0 : float or ndarray, shape (C,)
        ``y[-1]``, the output before the first sample (default 0).

    Returns
    -------
    ndarray, shape (n, C)
        The filtered signal.

    Notes
    -----
    Implemented with ``scipy.signal.lfilter(b=[zeta], a=[1, zeta - 1])``; its direct-form-II
    transposed state for ``y[-1] = y0`` is ``zi = (1 - zeta) * y0``. The -3 dB corner is
    about ``zeta * fs / (2 pi)``: 1.0 Hz for zeta = 0.00628 at 1 kHz (see :func:`lowpass_gain`).
    """
    b, a = _lpf_coeffs(float(zeta))
    arr = _as_2d(x, "x")
    n, c = arr.shape
    y_init = np.broadcast_to(np.asarray(y0, dtype=np.float64), (c,))
    if n == 0:
        return np.zeros((0, c))
    zi = ((1.0 - zeta) * y_init)[None, :]
    y, _ = _sig.lfilter(b, a, arr, axis=0, zi=zi)
    return np.asarray(y)


def lowpass_gain(zeta: float, f_hz: float | np.ndarray, fs_hz: float) -> np.ndarray:
    """Magnitude response ``|H(f)|`` of the Eq. 2 low-pass at frequency ``f_hz`` for rate ``fs_hz``."""
    w = 2.0 * np.pi * np.asarray(f_hz, dtype=np.float64) / fs_hz
    return np.asarray(np.abs(zeta / (1.0 - (1.0 - zeta) * np.exp(-1j * w))))


def alias_gain(cfg: FeatureConfig, fs_hz: float) -> float:
    """Worst-case gain of the Eq. 2 low-pass at or above the model-rate Nyquist frequency.

    :func:`decimate` keeps every ``factor``-th sample without a further anti-alias filter.
    Whatever survives the low-pass above ``model_rate_hz / 2`` folds back into the decimated
    features; this is the largest fraction that can survive (the first-order response falls
    monotonically up to ``fs/2``, so it is the gain at ``model_rate_hz / 2``). For the paper's
    zeta = 0.00628 at 1 kHz and a 100 Hz model rate it is 0.020 (-34 dB); the moving RMS in
    front of it attenuates further, so no extra filter is needed.
    """
    f = np.linspace(cfg.model_rate_hz / 2.0, fs_hz / 2.0, 512)
    return float(np.max(lowpass_gain(cfg.lpf_zeta, f, fs_hz)))


# ----------------------------------------------------------------------------- denoiser
@dataclass(eq=False)
class Denoiser:
    """Causal band-pass (Butterworth, second-order sections) plus mains notch filters.

    Parameters
    ----------
    fs_hz : float
        EMG sample rate, Hz.
    bandpass_hz : tuple of float
        Requested (low, high) corners, Hz (paper-typical 20-450 Hz).
    notch_hz : tuple of float
        Mains frequencies to notch (50 and/or 60 Hz; empty for none).
    notch_q : float
        Quality factor of each notch.
    order : int
        Butterworth order of the band-pass.

    Attributes
    ----------
    bandpass_hz_ : tuple of float or None
        Corners actually used; None when no band-pass/high-pass is applied.
    highpass_only_ : bool
        True when the upper corner was dropped (see Notes).
    notch_hz_ : tuple of float
        Notches actually used.
    sos_ : ndarray, shape (n_sections, 6)
        The whole cascade; zero sections when nothing is applied.
    notes : list of str
        Human-readable record of every corner that was clipped or dropped.

    Notes
    -----
    Corners must stay below Nyquist, so they are checked against ``0.95 * fs/2``. An upper
    corner at or above it (e.g. 450 Hz for 200 Hz Myo data, Nyquist 100 Hz) is dropped and the
    band-pass becomes a high-pass at the lower corner (the acquisition's own anti-alias filter
    already band-limits such data). If even the lower corner is at or above it, no band-pass
    is applied. A notch at or above it is
    skipped. All of this is listed in :attr:`notes`; with nothing left the denoiser is the
    identity (:attr:`active` is False).

    The batch call :meth:`apply` and the streaming :meth:`process` share the initial state:
    the steady state for a constant input equal to the first sample.
    """

    fs_hz: float
    bandpass_hz: tuple[float, float] = (20.0, 450.0)
    notch_hz: tuple[float, ...] = (50.0,)
    notch_q: float = 30.0
    order: int = 4
    bandpass_hz_: tuple[float, float] | None = field(init=False, default=None)
    highpass_only_: bool = field(init=False, default=False)
    notch_hz_: tuple[float, ...] = field(init=False, default=())
    sos_: np.ndarray = field(init=False, repr=False)
    notes: list[str] = field(init=False, default_factory=list)
    _zi_unit: np.ndarray = field(init=False, repr=False)
    _state: np.ndarray | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        if not self.fs_hz > 0:
            raise ValueError(f"Denoiser.fs_hz must be > 0, got {self.fs_hz}")
        lo, hi = (float(v) for v in self.bandpass_hz)
        if not 0 < lo < hi:
            raise ValueError(f"Denoiser.bandpass_hz must satisfy 0 < low < high, got {self.bandpass_hz}")
        if self.order < 1:
            raise ValueError(f"Denoiser.order must be >= 1, got {self.order}")
        if not self.notch_q > 0:
            raise ValueError(f"Denoiser.notch_q must be > 0, got {self.notch_q}")
        limit = _NYQ_FRACTION * self.fs_hz / 2.0
        sections: list[np.ndarray] = []
        if lo >= limit:
            self.notes.append(
                f"band-pass disabled: low corner {lo:g} Hz is not below 0.95 x Nyquist ({limit:g} Hz) at {self.fs_hz:g} Hz"
            )
        elif hi >= limit:
            self.notes.append(
                f"band-pass upper corner {hi:g} Hz dropped (not below 0.95 x Nyquist = {limit:g} Hz at "
                f"{self.fs_hz:g} Hz): high-pass at {lo:g} Hz only"
            )
            self.bandpass_hz_ = (lo, self.fs_hz / 2.0)
            self.highpass_only_ = True
            sections.append(np.asarray(_sig.butter(self.order, lo, "highpass", fs=self.fs_hz, output="sos")))
        else:
            self.bandpass_hz_ = (lo, hi)
            sections.append(np.asarray(_sig.butter(self.order, [lo, hi], "bandpass", fs=self.fs_hz, output="sos")))
        used: list[float] = []
        for f0 in self.notch_hz:
            f0 = float(f0)
            if not 0 < f0 < limit:
                self.notes.append(f"notch {f0:g} Hz skipped: not in (0, {limit:g}) Hz at {self.fs_hz:g} Hz")
                continue
            bn, an = _sig.iirnotch(f0, self.notch_q, fs=self.fs_hz)
            sections.append(np.asarray(_sig.tf2sos(bn, an)))
            used.append(f0)
        self.notch_hz_ = tuple(used)
        self.sos_ = np.vstack(sections) if sections else np.zeros((0, 6))
        self._zi_unit = np.asarray(_sig.sosfilt_zi(self.sos_)) if sections else np.zeros((0, 2))

    @classmethod
    def from_config(cls, cfg: FeatureConfig, fs_hz: float) -> Denoiser:
        """The denoiser described by a :class:`~myocollab.config.FeatureConfig` at rate ``fs_hz``."""
        return cls(
            fs_hz=fs_hz,
            bandpass_hz=cfg.bandpass_hz,
            notch_hz=cfg.notch_hz,
            notch_q=cfg.notch_q,
            order=cfg.bandpass_order,
        )

    @property
    def active(self) -> bool:
        """False when every stage was dropped and the denoiser passes data through."""
        return self.sos_.shape[0] > 0

    def _initial_state(self, first: np.ndarray) -> np.ndarray:
        # (C, n_sections, 2): steady state for a constant input equal to ``first`` (C,)
        return first[:, None, None] * self._zi_unit[None, :, :]

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Filter a whole recording (fresh state; does not touch the streaming state).

        Parameters
        ----------
        x : ndarray, shape (n, C), mV

        Returns
        -------
        ndarray, shape (n, C), mV
        """
        arr = _as_2d(x, "x")
        if not self.active or arr.shape[0] == 0:
            return arr.copy()
        y, _ = _sig.sosfilt(self.sos_, arr, axis=0, zi=np.moveaxis(self._initial_state(arr[0]), 0, 2))
        return np.asarray(y)

    def reset(self) -> None:
        """Forget the streaming state (the next chunk starts like :meth:`apply`)."""
        self._state = None

    def process(self, chunk: np.ndarray) -> np.ndarray:
        """Filter the next chunk of a stream, carrying the state; any length m >= 0.

        Parameters
        ----------
        chunk : ndarray, shape (m, C), mV

        Returns
        -------
        ndarray, shape (m, C), mV
        """
        arr = _as_2d(chunk, "chunk")
        if not self.active or arr.shape[0] == 0:
            return arr.copy()
        if self._state is None:
            self._state = self._initial_state(arr[0])
        elif self._state.shape[0] != arr.shape[1]:
            raise ValueError(f"chunk has {arr.shape[1]} channels, the stream has {self._state.shape[0]}")
        y, self._state = _sosfilt_kernel(self.sos_, arr, self._state)
        return y


# ----------------------------------------------------------------------------- whole chain
def extract_features(emg: np.ndarray, fs_hz: float, cfg: FeatureConfig | None = None) -> np.ndarray:
    """Amplitude features of a whole recording at the EMG rate: denoise -> RMS -> LPF.

    Parameters
    ----------
    emg : ndarray, shape (n, C), mV
        Raw EMG.
    fs_hz : float
        Its sample rate, Hz.
    cfg : FeatureConfig, optional
        Settings (paper defaults when omitted).

    Returns
    -------
    ndarray, shape (n, C), mV RMS
        ``E_LPF`` at the EMG rate; pass through :func:`decimate` with ``cfg.decimation(fs_hz)``
        (or use :func:`extract_decimated`) for the model rate.
    """
    cfg = cfg or FeatureConfig()
    raw = _as_2d(emg, "emg")
    n, c = raw.shape
    if n == 0:
        return np.empty((0, c))
    # The whole recording goes through the streaming chain in one compiled pass (denoise, RMS
    # and low-pass per sample: each value is read once); the result equals the streaming form for
    # any chunking exactly and lowpass(moving_rms(Denoiser.apply(emg))) to ~1e-15 (tested to 1e-11).
    sf = StreamingFeatures(cfg, c, fs_hz)
    try:
        return sf.process(raw)
    except ValueError:
        bad = np.argwhere(~np.isfinite(raw))
        where = f" (first at row {bad[0][0]}, channel {bad[0][1]})" if bad.size else ""
        raise ValueError(f"emg holds a non-finite value{where}") from None


def extract_decimated(emg: np.ndarray, fs_hz: float, cfg: FeatureConfig | None = None) -> np.ndarray:
    """:func:`extract_features` followed by :func:`decimate` to ``cfg.model_rate_hz``.

    Returns
    -------
    ndarray, shape (n // factor, C), mV RMS
        Row ``k`` is the feature at EMG sample ``(k + 1) * factor - 1``.
    """
    cfg = cfg or FeatureConfig()
    return decimate(extract_features(emg, fs_hz, cfg), cfg.decimation(fs_hz))


# ----------------------------------------------------------------------------- decimation
def decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Keep the last sample of each block of ``factor``: ``x[factor - 1::factor]``.

    Causal (row ``k`` only depends on samples up to ``(k + 1) * factor - 1``) and without an
    extra anti-alias filter, which Eq. 2 makes unnecessary (see :func:`alias_gain`). A
    trailing incomplete block is dropped.

    Parameters
    ----------
    x : ndarray, shape (n, ...)
    factor : int
        >= 1 (``FeatureConfig.decimation(fs_hz)``).

    Returns
    -------
    ndarray, shape (n // factor, ...)
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"decimation factor must be >= 1, got {factor}")
    return np.asarray(x)[factor - 1 :: factor]


class StreamingDecimator:
    """Streaming form of :func:`decimate`: equal to the batch result for any chunking.

    Parameters
    ----------
    factor : int
        Keep every ``factor``-th sample (the last of each block), >= 1.
    """

    def __init__(self, factor: int) -> None:
        if int(factor) < 1:
            raise ValueError(f"decimation factor must be >= 1, got {factor}")
        self.factor = int(factor)
        self._seen = 0

    def reset(self) -> None:
        """Start a new stream (the next sample is sample 0)."""
        self._seen = 0

    def start(self) -> int:
        """Index, within the next chunk, of its first row that the batch :func:`decimate` keeps
        (the kept rows are ``start, start + factor, ...``)."""
        return (self.factor - 1 - self._seen) % self.factor

    def advance(self, m: int) -> None:
        """Count ``m`` consumed samples (what :meth:`process` does after selecting its rows)."""
        self._seen += int(m)

    def process(self, chunk: np.ndarray) -> np.ndarray:
        """Rows of ``chunk`` (shape (m, ...)) that the batch :func:`decimate` keeps."""
        arr = np.asarray(chunk)
        start = self.start()
        self.advance(arr.shape[0])
        return arr[start :: self.factor]


# ----------------------------------------------------------------------------- fused kernel
@kernel
def _fused_chain(
    x: np.ndarray,
    sos: np.ndarray,
    st_in: np.ndarray,
    st_out: np.ndarray,
    pos: int,
    period: int,
    b0: float,
    keep: float,
    out: np.ndarray,
) -> int:  # pragma: no cover - compiled by numba (tested against the stage functions)
    """denoise -> moving RMS -> low-pass in one pass over ``x`` (m, C); returns the new ``pos``,
    or -1 when an output is not finite (NaN/inf in the chunk; ``st_out`` is then garbage).

    The state (read from ``st_in``, written to ``st_out``, so a rejected chunk leaves it untouched)
    is one row per channel, ``[z (2 n_sections) | ring (N) | S, err, y]``:

    * ``z``: the cascade's state, updated with scipy's ``_sosfilt`` recurrence in its order of
      operations (``n_sections`` may be 0: no denoiser);
    * ``ring``: the last N squared (denoised) samples, slot ``pos % N`` the oldest; ``pos`` is the
      stream's sample index modulo ``period`` (a multiple of N);
    * the window sum of squares S, its accumulated rounding error and the low-pass output y[-1].

    S is updated per sample by adding the new square and subtracting the one leaving the window,
    each with an error-free TwoSum whose error is accumulated (so S + error is the window sum to
    ~1e-16 relative even in a quiet window right after a loud one); every ``period`` samples (at
    positions fixed by the stream index, not by the chunking) S is recomputed from the ring, also
    compensated, so the O(n eps^2) residue cannot build up over a session. The RMS is
    ``sqrt(max(S, 0))`` and the low-pass ``y = b0 * sqrt(S) + keep * y[-1]`` with
    ``b0 = zeta / sqrt(N)`` and ``keep = 1 - zeta`` (Eq. 1's 1/N folded into Eq. 2's weight).
    """
    m, c = x.shape
    n_sec = sos.shape[0]
    zl = 2 * n_sec
    n_win = st_in.shape[1] - zl - 3
    ok = True
    z = np.empty((n_sec, 4))  # lane a: [:, 0:2], lane b: [:, 2:4]
    # Channels in pairs (lanes a and b): two independent dependency chains per loop iteration
    # hide the latency of the recurrences (~1.7x over one channel at a time); an odd last channel
    # runs with an idle lane b that reads zeros and writes nothing.
    for ca in range(0, c, 2):
        cb = ca + 1
        has_b = cb < c
        if not has_b:
            cb = ca  # read-only below; every write to lane b is guarded
        for k in range(n_sec):
            z[k, 0] = st_in[ca, 2 * k]
            z[k, 1] = st_in[ca, 2 * k + 1]
            z[k, 2] = st_in[cb, 2 * k] if has_b else 0.0
            z[k, 3] = st_in[cb, 2 * k + 1] if has_b else 0.0
        ra = st_out[ca, zl : zl + n_win]
        rb = st_out[cb, zl : zl + n_win] if has_b else np.zeros(n_win)
        for j in range(n_win):
            ra[j] = st_in[ca, zl + j]
            if has_b:
                rb[j] = st_in[cb, zl + j]
        sa, ea, ya = st_in[ca, zl + n_win], st_in[ca, zl + n_win + 1], st_in[ca, zl + n_win + 2]
        if has_b:
            sb, eb, yb = st_in[cb, zl + n_win], st_in[cb, zl + n_win + 1], st_in[cb, zl + n_win + 2]
        else:
            sb, eb, yb = 0.0, 0.0, 0.0
        p = pos % n_win
        cnt = pos - p  # whole windows since the last recomputation, in samples
        for i in range(m):
            xa = x[i, ca]
            xb = x[i, cb] if has_b else 0.0
            for k in range(n_sec):
                na = sos[k, 0] * xa + z[k, 0]
                nb = sos[k, 0] * xb + z[k, 2]
                z[k, 0] = sos[k, 1] * xa - sos[k, 4] * na + z[k, 1]
                z[k, 2] = sos[k, 1] * xb - sos[k, 4] * nb + z[k, 3]
                z[k, 1] = sos[k, 2] * xa - sos[k, 5] * na
                z[k, 3] = sos[k, 2] * xb - sos[k, 5] * nb
                xa = na
                xb = nb
            qa = xa * xa
            qb = xb * xb
            oa = ra[p]
            ob = rb[p]
            ra[p] = qa
            rb[p] = qb
            t = sa + qa  # TwoSum(s, q)
            u = sb + qb
            bt = t - sa
            bu = u - sb
            ea += (sa - (t - bt)) + (qa - bt)
            eb += (sb - (u - bu)) + (qb - bu)
            sa = t
            sb = u
            t = sa - oa  # TwoSum(s, -old)
            u = sb - ob
            bt = t - sa
            bu = u - sb
            ea += (sa - (t - bt)) + (-oa - bt)
            eb += (sb - (u - bu)) + (-ob - bu)
            sa = t
            sb = u
            wa = sa + ea
            wb = sb + eb
            r1 = 0.0 if wa <= 0.0 else np.sqrt(wa)  # NaN propagates to y
            r2 = 0.0 if wb <= 0.0 else np.sqrt(wb)
            ya = b0 * r1 + keep * ya
            yb = b0 * r2 + keep * yb
            out[i, ca] = ya
            if has_b:
                out[i, cb] = yb
            p += 1
            if p == n_win:  # the ring wrapped
                p = 0
                cnt += n_win
                if cnt == period:  # recompute the window sums from the rings (compensated)
                    cnt = 0
                    sa, ea, sb, eb = 0.0, 0.0, 0.0, 0.0
                    for j in range(n_win):
                        qa = ra[j]
                        qb = rb[j]
                        t = sa + qa
                        u = sb + qb
                        bt = t - sa
                        bu = u - sb
                        ea += (sa - (t - bt)) + (qa - bt)
                        eb += (sb - (u - bu)) + (qb - bu)
                        sa = t
                        sb = u
        # a non-finite sample poisons every later output (the IIR stages carry it), in
        # particular the last one of its channel
        ok = ok and np.isfinite(ya) and np.isfinite(yb)
        for k in range(n_sec):
            st_out[ca, 2 * k] = z[k, 0]
            st_out[ca, 2 * k + 1] = z[k, 1]
            if has_b:
                st_out[cb, 2 * k] = z[k, 2]
                st_out[cb, 2 * k + 1] = z[k, 3]
        st_out[ca, zl + n_win], st_out[ca, zl + n_win + 1], st_out[ca, zl + n_win + 2] = sa, ea, ya
        if has_b:
            st_out[cb, zl + n_win], st_out[cb, zl + n_win + 1], st_out[cb, zl + n_win + 2] = sb, eb, yb
    return (pos + m) % period if ok else -1


# ----------------------------------------------------------------------------- streaming
class StreamingFeatures:
    """Online form of :func:`extract_features` with carried state.

    Parameters
    ----------
    cfg : FeatureConfig
        Settings (the same object the batch features were computed with).
    n_channels : int
        C, the number of EMG channels of the stream.
    fs_hz : float
        EMG rate, Hz.

    Notes
    -----
    Holds the denoiser's filter state, the last ``N`` squared (denoised) samples with their
    compensated running sum (the RMS window) and the last low-pass output, and runs all three
    stages in one compiled pass (``_fused_chain``). The result does not depend on the chunking
    at all (bit for bit: the periodic exact recomputation of the window sum happens at fixed
    stream positions), so ``process`` on consecutive chunks returns exactly what
    :func:`extract_features` returns for their concatenation; both equal the composed stage
    functions (``lowpass(moving_rms(Denoiser.apply(x)))``) to ~1e-15 relative (tested to
    1e-11). A 50-sample x 6-channel chunk takes a few microseconds (``bench_features.py``).
    """

    def __init__(self, cfg: FeatureConfig, n_channels: int, fs_hz: float) -> None:
        if int(n_channels) < 1:
            raise ValueError(f"n_channels must be >= 1, got {n_channels}")
        if not fs_hz > 0:
            raise ValueError(f"fs_hz must be > 0, got {fs_hz}")
        _lpf_coeffs(cfg.lpf_zeta)  # validates zeta
        self.cfg = cfg
        self.n_channels = int(n_channels)
        self.fs_hz = float(fs_hz)
        self.denoiser: Denoiser | None = Denoiser.from_config(cfg, fs_hz) if cfg.denoise else None
        active = self.denoiser is not None and self.denoiser.active
        self._sos = np.ascontiguousarray(self.denoiser.sos_ if active and self.denoiser is not None else np.zeros((0, 6)))
        self._b0 = cfg.lpf_zeta / math.sqrt(cfg.rms_window)  # folds Eq. 1's 1/N into Eq. 2
        self._keep = 1.0 - cfg.lpf_zeta
        n = cfg.rms_window
        self._period = n * max(1, -(-_RECOMPUTE_EVERY // n))  # a multiple of N near _RECOMPUTE_EVERY
        self._chain: Any = _fused_chain  # compiled on first use; warm_up() binds the compiled one
        self.reset()

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the kernel now, then :meth:`reset`."""
        self._chain = _fused_chain.compiled()
        self.process(np.zeros((2, self.n_channels)))
        self.reset()

    def reset(self) -> None:
        """Start a new stream: zero RMS history, ``E_LPF[-1] = 0``, fresh denoiser state."""
        n, c = self.cfg.rms_window, self.n_channels
        width = 2 * self._sos.shape[0] + n + 3  # [denoiser state | ring of squares | S, err, y]
        self._st, self._st_next = np.zeros((c, width)), np.zeros((c, width))
        self._started = False  # the denoiser state is set from the first sample (steady state)
        self._pos = 0
        if self.denoiser is not None:
            self.denoiser.reset()

    def process(self, chunk: np.ndarray) -> np.ndarray:
        """Features of the next chunk.

        Parameters
        ----------
        chunk : ndarray, shape (m, C), mV
            Raw EMG samples that arrived since the last call, m >= 0.

        Returns
        -------
        ndarray, shape (m, C), mV RMS
            ``E_LPF`` for each sample of the chunk.

        Raises
        ------
        ValueError
            On a wrong shape, or when the chunk holds NaN/inf; such a chunk is discarded and
            the state kept (the stream continues as if it never came).
        """
        x = np.ascontiguousarray(chunk, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise ValueError(f"chunk must have shape (m, {self.n_channels}), got {x.shape}")
        m = x.shape[0]
        if m == 0:
            return np.zeros((0, self.n_channels))
        out = np.empty((m, self.n_channels))
        st_in, st_out, pos = self.kernel_state(x)
        pos = self._chain(x, self._sos, st_in, st_out, pos, self._period, self._b0, self._keep, out)
        self.commit(pos)
        return out

    @property
    def kernel_constants(self) -> tuple[np.ndarray, int, float, float]:
        """``_fused_chain``'s fixed arguments ``(sos, period, b0, keep)`` (see :meth:`kernel_state`)."""
        return self._sos, self._period, self._b0, self._keep

    def kernel_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """``_fused_chain``'s per-chunk arguments ``(state_in, state_out, pos)`` for the chunk
        ``x`` (m, C), C-contiguous float64.

        :meth:`process` passes the kernel's return value to :meth:`commit` afterwards. Before
        the first chunk of a stream the state handed out is a copy carrying the denoiser's
        steady state for ``x[0]``; this object's own state changes only in :meth:`commit`.

        The streaming force estimator's chunk kernel keeps the features' state in its own
        buffer: it calls this only for the first chunk of a stream (its ``state_in``, the
        initial state) and :meth:`commit` only with -1, to raise the refusal message.
        """
        st = self._st
        if not self._started and self.denoiser is not None and self._sos.shape[0]:
            st = st.copy()
            st[:, : 2 * self._sos.shape[0]] = self.denoiser._initial_state(x[0]).reshape(self.n_channels, -1)
        return st, self._st_next, self._pos

    def commit(self, pos: int) -> None:
        """Adopt the state ``_fused_chain`` wrote (its return value ``pos``), or raise when it
        returned -1 (a non-finite output: the chunk is discarded and the old state kept)."""
        if pos < 0:  # the new state went to the spare buffer only: the old one is kept
            raise ValueError("chunk holds or squares to a non-finite EMG value; it was discarded and the state kept "
                             "(finite samples of order 1e150 or more overflow the RMS: check the EMG unit)")
        self._st, self._st_next = self._st_next, self._st
        self._pos = pos
        self._started = True

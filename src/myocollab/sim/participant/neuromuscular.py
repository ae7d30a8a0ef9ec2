"""Activation dynamics and surface-EMG synthesis, vectorised over muscles and samples.

Activation dynamics (Thelen 2003 form of Zajac 1989): ``da/dt = (u - a) / tau(u, a)`` with
``tau = tau_act (0.5 + 1.5 a)`` while activating (u > a) and ``tau_deact / (0.5 + 1.5 a)``
while relaxing. Within one sub-step ``tau`` is frozen at its start value and the excitation
``u`` ramps linearly to its new target, so the response has a closed form (no per-sample
Python loop).

Surface EMG (the classic amplitude-modulated noise model, e.g. Hogan & Mann 1980; Farina &
Merletti 2000): each muscle's signal is band-limited Gaussian noise of unit variance times an
envelope ``e(u)``, the inverse of the activation-EMG relation of Lloyd & Besier (2003),
``u = (exp(A e) - 1) / (exp(A) - 1)`` -> ``e = log(1 + u (exp(A) - 1)) / A``. Electrodes see a
crosstalk mixture of the muscle signals, scaled by their gain, plus white electrode noise and
mains hum at the mains frequency and its third harmonic.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import signal


def time_constants(u_target: np.ndarray, a0: np.ndarray, tau_act_s: float, tau_deact_s: float) -> np.ndarray:
    """``tau(u, a)`` of the activation dynamics, shape (M,), s."""
    k = 0.5 + 1.5 * a0
    return np.where(u_target > a0, tau_act_s * k, tau_deact_s / k)


def activation_response(
    a0: np.ndarray, u_start: np.ndarray, u_end: np.ndarray, tau_s: np.ndarray, n: int, ramp_n: int, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Excitation and activation over ``n`` samples of one sub-step (closed form).

    The excitation ramps linearly from ``u_start`` to ``u_end`` over ``ramp_n`` samples and
    stays at ``u_end`` after that; activation follows the first-order law with ``tau_s``.

    Parameters
    ----------
    a0, u_start, u_end, tau_s : ndarray, shape (M,)
        Activation at the start, excitation at the start and its target, time constants (s).
    n : int
        Samples to produce (the first one is ``dt_s`` after the start).
    ramp_n : int
        Length of the excitation ramp, samples (>= 1).
    dt_s : float
        Sample period, s.

    Returns
    -------
    u, a : ndarray, shape (n, M)
        Excitation and activation at the samples.
    """
    ramp_n = max(int(ramp_n), 1)
    m = min(n, ramp_n)
    t = sample_times(m, dt_s)
    slope = (u_end - u_start) / (ramp_n * dt_s)  # per second
    u = u_start + t * slope
    st = slope * tau_s
    a = (u - st) + (a0 - u_start + st) * np.exp(t * (-1.0 / tau_s))
    if n > ramp_n:
        u_m = u[-1]
        a_m = a[-1]
        after = u_m + (a_m - u_m) * np.exp(sample_times(n - ramp_n, dt_s) * (-1.0 / tau_s))
        u = np.concatenate([u, np.broadcast_to(u_m, after.shape)])
        a = np.concatenate([a, after])
    return u, a


_TIMES: dict[tuple[int, float], np.ndarray] = {}


def sample_times(n: int, dt_s: float) -> np.ndarray:
    """``(1..n) * dt_s`` as a column, cached (read-only)."""
    key = (n, dt_s)
    t = _TIMES.get(key)
    if t is None:
        t = (np.arange(1, n + 1, dtype=np.float64) * dt_s)[:, None]
        t.setflags(write=False)
        if len(_TIMES) < 256:
            _TIMES[key] = t
    return t


def emg_envelope(u: np.ndarray, shape_a: np.ndarray, expm1_a: np.ndarray | None = None) -> np.ndarray:
    """Normalised EMG amplitude for excitation ``u`` (inverse Lloyd & Besier relation).

    Parameters
    ----------
    u : ndarray, shape (..., M), in [0, 1]
    shape_a : ndarray, shape (M,), in [-3, 0)
    expm1_a : ndarray, shape (M,), optional
        ``expm1(shape_a)``, precomputed by callers on a hot path.

    Returns
    -------
    ndarray, shape (..., M), in [0, 1]; equals ``u`` at 0 and 1, below it in between.
    """
    k = np.expm1(shape_a) if expm1_a is None else expm1_a
    return np.log1p(np.minimum(np.maximum(u, 0.0), 1.0) * k) / shape_a


class NoiseBank:
    """Pre-generated noise served in arbitrary chunk sizes (same samples for any chunking).

    Draws blocks of ``block`` rows of white Gaussian noise of width ``width`` from its own
    generator, optionally passes the first ``n_filtered`` columns through a second-order-
    sections filter (state carried across blocks) and scales each column. Serving from blocks
    makes a 10-sample request as cheap as a slice, and the samples do not depend on how the
    caller chunks its requests.

    Parameters
    ----------
    rng : numpy.random.Generator
    width : int
        Columns.
    scale : ndarray, shape (width,)
        Per-column factor applied after filtering.
    sos : ndarray, shape (n_sections, 6), optional
        Filter for the first ``n_filtered`` columns.
    n_filtered : int
    block : int
        Rows generated at a time.
    walk : tuple of 2 int, optional
        Columns ``walk[0]:walk[1]`` are integrated over rows (a random walk whose increments
        are the scaled noise), continuing across blocks.
    deterministic : callable, optional
        ``deterministic(first_row_index, rows) -> (rows, k)`` added to the last ``k`` columns
        (e.g. mains hum, a function of the absolute sample index).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        width: int,
        scale: np.ndarray,
        sos: np.ndarray | None = None,
        n_filtered: int = 0,
        block: int = 2000,
        walk: tuple[int, int] | None = None,
        deterministic: Callable[[int, int], np.ndarray] | None = None,
    ) -> None:
        self.rng = rng
        self.width = int(width)
        self.scale = np.asarray(scale, dtype=np.float64)
        self.sos = sos
        self.n_filtered = int(n_filtered) if sos is not None else 0
        self.block = int(block)
        self.walk = walk
        self.deterministic = deterministic
        self._zi = None if sos is None else np.zeros((sos.shape[0], 2, self.n_filtered))
        self._walk_end = np.zeros(0 if walk is None else walk[1] - walk[0])
        self._buf = np.empty((0, self.width))
        self._pos = 0
        self._generated = 0

    def _refill(self, need: int) -> None:
        rest = self._buf[self._pos :]
        rows = max(self.block, need - rest.shape[0])
        new = self.rng.standard_normal((rows, self.width))
        if self.sos is not None and self.n_filtered:
            new[:, : self.n_filtered], self._zi = signal.sosfilt(self.sos, new[:, : self.n_filtered], axis=0, zi=self._zi)
        new *= self.scale
        if self.walk is not None:
            lo, hi = self.walk
            new[:, lo:hi] = self._walk_end + np.cumsum(new[:, lo:hi], axis=0)
            self._walk_end = new[-1, lo:hi].copy()
        if self.deterministic is not None:
            extra = self.deterministic(self._generated, rows)
            new[:, self.width - extra.shape[1] :] += extra
        self._generated += rows
        self._buf = np.concatenate([rest, new]) if rest.shape[0] else new
        self._pos = 0

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` rows, shape (n, width) (a view; do not modify)."""
        if self._pos + n > self._buf.shape[0]:
            self._refill(n)
        out = self._buf[self._pos : self._pos + n]
        self._pos += n
        return out


class EmgSynth:
    """Stateful surface-EMG generator for one session.

    Parameters
    ----------
    fs_hz : float
        Sample rate, Hz.
    band_hz : tuple[float, float]
        Spectrum corners of the muscle signals, Hz (clipped below 0.45 fs).
    mixing : ndarray, shape (C, M)
        Crosstalk matrix times electrode gains (mV at full envelope).
    noise_mv : ndarray, shape (C,)
        Electrode noise RMS, mV.
    hum_mv : ndarray, shape (C,)
        Mains hum amplitude, mV.
    hum_phase : ndarray, shape (2, C)
        Phases of the fundamental and third harmonic, rad.
    mains_hz : float
        Mains frequency, Hz.
    rng : numpy.random.Generator
        Noise source (owned by this synthesiser).
    """

    def __init__(
        self,
        fs_hz: float,
        band_hz: tuple[float, float],
        mixing: np.ndarray,
        noise_mv: np.ndarray,
        hum_mv: np.ndarray,
        hum_phase: np.ndarray,
        mains_hz: float,
        rng: np.random.Generator,
    ) -> None:
        lo, hi = band_hz
        hi = min(hi, 0.45 * fs_hz)
        lo = min(lo, 0.5 * hi)
        self.sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
        impulse = np.zeros(int(fs_hz * 2))
        impulse[0] = 1.0
        unit = 1.0 / float(np.sqrt(np.sum(signal.sosfilt(self.sos, impulse) ** 2)))
        self.mixing_t = np.ascontiguousarray(np.asarray(mixing, dtype=np.float64).T)  # (M, C)
        self.n_muscles, self.n_channels = self.mixing_t.shape
        self.noise_mv = np.asarray(noise_mv, dtype=np.float64)
        self.hum_mv = np.asarray(hum_mv, dtype=np.float64)
        self.hum_phase = np.asarray(hum_phase, dtype=np.float64)
        self.omega = 2.0 * np.pi * mains_hz / fs_hz
        scale = np.concatenate([np.full(self.n_muscles, unit), self.noise_mv])
        self._bank = NoiseBank(
            rng, self.n_muscles + self.n_channels, scale, self.sos, self.n_muscles, deterministic=self.hum
        )

    def hum(self, first: int, rows: int) -> np.ndarray:
        """Mains hum (fundamental and 0.25 x third harmonic) at samples ``first .. first+rows-1``, (rows, C) mV."""
        phase = self.omega * np.arange(first, first + rows, dtype=np.float64)[:, None]
        return self.hum_mv * (np.sin(phase + self.hum_phase[0]) + 0.25 * np.sin(3.0 * phase + self.hum_phase[1]))

    def synth(self, envelope: np.ndarray, gain: np.ndarray | None = None) -> np.ndarray:
        """Raw EMG for the next samples.

        Parameters
        ----------
        envelope : ndarray, shape (n, M)
            Normalised EMG amplitude per muscle.
        gain : ndarray, shape (C,), optional
            Extra per-electrode factor on the muscle signals for this chunk (posture effect).

        Returns
        -------
        ndarray, shape (n, C), mV
        """
        noise = self._bank.take(envelope.shape[0])
        emg = (envelope * noise[:, : self.n_muscles]) @ self.mixing_t
        if gain is not None:
            emg *= gain
        emg += noise[:, self.n_muscles :]  # electrode noise + hum
        return emg

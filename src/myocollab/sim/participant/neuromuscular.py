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
    k = np.arange(1, n + 1, dtype=np.float64)[:, None]
    ramp_n = max(int(ramp_n), 1)
    slope = (u_end - u_start) / (ramp_n * dt_s)  # per second
    t = k * dt_s
    t_ramp = np.minimum(t, ramp_n * dt_s)
    u = u_start + slope * t_ramp
    decay = np.exp(-t_ramp / tau_s)
    a_ramp = u - slope * tau_s + (a0 - u_start + slope * tau_s) * decay
    if n > ramp_n:
        a_m = a_ramp[ramp_n - 1]
        after = np.exp(-(t[ramp_n:] - ramp_n * dt_s) / tau_s)
        a_ramp[ramp_n:] = u_end + (a_m - u_end) * after
    return u, a_ramp


def emg_envelope(u: np.ndarray, shape_a: np.ndarray) -> np.ndarray:
    """Normalised EMG amplitude for excitation ``u`` (inverse Lloyd & Besier relation).

    Parameters
    ----------
    u : ndarray, shape (..., M), in [0, 1]
    shape_a : ndarray, shape (M,), in [-3, 0)

    Returns
    -------
    ndarray, shape (..., M), in [0, 1]; equals ``u`` at 0 and 1, below it in between.
    """
    return np.log1p(np.clip(u, 0.0, 1.0) * np.expm1(shape_a)) / shape_a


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
        self._unit = 1.0 / float(np.sqrt(np.sum(signal.sosfilt(self.sos, impulse) ** 2)))
        self.mixing_t = np.ascontiguousarray(np.asarray(mixing, dtype=np.float64).T)  # (M, C)
        self.noise_mv = np.asarray(noise_mv, dtype=np.float64)
        self.hum_mv = np.asarray(hum_mv, dtype=np.float64)
        self.hum_phase = np.asarray(hum_phase, dtype=np.float64)
        self.omega = 2.0 * np.pi * mains_hz / fs_hz
        self.rng = rng
        self.n_muscles = self.mixing_t.shape[0]
        self.reset()

    def reset(self) -> None:
        """Zero the filter state and the sample counter."""
        self._zi = np.zeros((self.sos.shape[0], 2, self.n_muscles))
        self._index = 0

    def synth(self, envelope: np.ndarray) -> np.ndarray:
        """Raw EMG for the next samples.

        Parameters
        ----------
        envelope : ndarray, shape (n, M)
            Normalised EMG amplitude per muscle.

        Returns
        -------
        ndarray, shape (n, C), mV
        """
        n = envelope.shape[0]
        white = self.rng.standard_normal((n, self.n_muscles))
        carrier, self._zi = signal.sosfilt(self.sos, white, axis=0, zi=self._zi)
        emg = (envelope * carrier) @ self.mixing_t
        emg *= self._unit
        phase = self.omega * np.arange(self._index, self._index + n, dtype=np.float64)[:, None]
        emg += self.hum_mv * (np.sin(phase + self.hum_phase[0]) + 0.25 * np.sin(3.0 * phase + self.hum_phase[1]))
        emg += self.rng.standard_normal(emg.shape) * self.noise_mv
        self._index += n
        return emg

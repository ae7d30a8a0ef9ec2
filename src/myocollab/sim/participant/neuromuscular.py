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

import math
from collections.abc import Callable

import numpy as np
from scipy import signal

from myocollab.jit import kernel

#: Degrees per radian (goniometer and IMU readings).
RAD2DEG = 180.0 / np.pi


@kernel
def _time_constants_k(u_target: np.ndarray, a0: np.ndarray, tau_act_s: float, tau_deact_s: float, out: np.ndarray) -> None:  # pragma: no cover - numba
    """:func:`time_constants` into ``out`` (M,)."""
    for j in range(a0.shape[0]):
        k = 0.5 + 1.5 * a0[j]
        out[j] = tau_act_s * k if u_target[j] > a0[j] else tau_deact_s / k


def time_constants(u_target: np.ndarray, a0: np.ndarray, tau_act_s: float, tau_deact_s: float) -> np.ndarray:
    """``tau(u, a)`` of the activation dynamics, shape (M,), s."""
    a0 = np.ascontiguousarray(a0, dtype=np.float64)
    out = np.empty(a0.shape[0])
    _time_constants_k.compiled()(np.ascontiguousarray(u_target, dtype=np.float64), a0, float(tau_act_s), float(tau_deact_s), out)
    return out


@kernel
def _activation_k(
    a0: np.ndarray, u_start: np.ndarray, u_end: np.ndarray, tau_s: np.ndarray, n: int, ramp_n: int, dt_s: float,
    u: np.ndarray, a: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested through activation_response)
    """:func:`activation_response` into ``u``, ``a`` (n, M) (the closed form, sample by sample)."""
    rn = max(ramp_n, 1)
    m = min(n, rn)
    for j in range(a0.shape[0]):
        slope = (u_end[j] - u_start[j]) / (rn * dt_s)  # per second
        st = slope * tau_s[j]
        c = -1.0 / tau_s[j]
        base = a0[j] - u_start[j] + st
        for i in range(m):
            t = (i + 1.0) * dt_s
            uu = u_start[j] + t * slope
            u[i, j] = uu
            a[i, j] = (uu - st) + base * math.exp(t * c)
        if n > rn:
            u_m = u[m - 1, j]
            d = a[m - 1, j] - u_m
            for i in range(n - rn):
                u[rn + i, j] = u_m
                a[rn + i, j] = u_m + d * math.exp(((i + 1.0) * dt_s) * c)


def activation_response(
    a0: np.ndarray, u_start: np.ndarray, u_end: np.ndarray, tau_s: np.ndarray, n: int, ramp_n: int, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Excitation and activation over ``n`` samples of one sub-step (closed form).

    The excitation ramps linearly from ``u_start`` to ``u_end`` over ``ramp_n`` samples and
    stays at ``u_end`` after that; activation follows the first-order law with ``tau_s``:
    ``a(t) = (u(t) - slope tau) + (a0 - u_start + slope tau) exp(-t / tau)`` on the ramp,
    ``a(t) = u_end + (a_ramp_end - u_end) exp(-t' / tau)`` after it.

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
    f = np.ascontiguousarray
    a0 = f(a0, dtype=np.float64)
    u, a = np.empty((int(n), a0.shape[0])), np.empty((int(n), a0.shape[0]))
    _activation_k.compiled()(a0, f(u_start, dtype=np.float64), f(u_end, dtype=np.float64), f(tau_s, dtype=np.float64),
                             int(n), int(ramp_n), float(dt_s), u, a)
    return u, a


@kernel
def _envelope_k(u: np.ndarray, shape_a: np.ndarray, expm1_a: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """:func:`emg_envelope` of ``u`` (n, M) into ``out`` (n, M)."""
    for i in range(u.shape[0]):
        for j in range(u.shape[1]):
            out[i, j] = math.log1p(min(max(u[i, j], 0.0), 1.0) * expm1_a[j]) / shape_a[j]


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
    shape_a = np.ascontiguousarray(shape_a, dtype=np.float64)
    k = np.expm1(shape_a) if expm1_a is None else np.ascontiguousarray(expm1_a, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    u2 = np.ascontiguousarray(u.reshape(-1, u.shape[-1]) if u.ndim else u.reshape(1, 1))
    out = np.empty(u2.shape)
    _envelope_k.compiled()(u2, np.broadcast_to(shape_a, (u2.shape[1],)), np.broadcast_to(k, (u2.shape[1],)), out)
    return out.reshape(u.shape)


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

    def take_noise(self, n: int) -> np.ndarray:
        """The next ``n`` rows of the synthesiser's noise: unit band-limited muscle signals (M
        columns), then electrode noise plus hum (C columns), shape (n, M + C) (a view)."""
        return self._bank.take(n)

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
        env = np.ascontiguousarray(envelope, dtype=np.float64)
        emg = np.empty((env.shape[0], self.n_channels))
        g = np.ones(self.n_channels) if gain is None else np.ascontiguousarray(gain, dtype=np.float64)
        _mix_k.compiled()(env, self.take_noise(env.shape[0]), self.mixing_t, g, gain is not None, emg)
        return emg


@kernel
def _mix_k(
    envelope: np.ndarray, noise: np.ndarray, mixing_t: np.ndarray, gain: np.ndarray, has_gain: bool, out: np.ndarray
) -> None:  # pragma: no cover - compiled by numba (tested through EmgSynth.synth)
    """Electrode signals (n, C) into ``out``: the muscle signals ``envelope * noise[:, :M]``
    mixed by ``mixing_t`` (M, C) (BLAS, as numpy's ``@``), times ``gain`` (C,) when
    ``has_gain``, plus the electrode noise and hum ``noise[:, M:]``."""
    n, m = envelope.shape
    sig = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            sig[i, j] = envelope[i, j] * noise[i, j]
    emg = np.dot(sig, mixing_t)
    for i in range(n):
        for c in range(emg.shape[1]):
            v = emg[i, c] * gain[c] if has_gain else emg[i, c]
            out[i, c] = v + noise[i, m + c]


@kernel
def synth_chunk_kernel(
    a_target: np.ndarray, draw: np.ndarray, motor: np.ndarray, rho_m: float, motor_cv: float,
    u_prev: np.ndarray, a_prev: np.ndarray, tau_act_s: float, tau_deact_s: float, n: int, ramp_n: int, dt_s: float,
    delay: np.ndarray, pinv_jt: np.ndarray, r: np.ndarray, fa: np.ndarray, fp: np.ndarray, tg: np.ndarray,
    posture_gain: np.ndarray, q: np.ndarray, q_prev: np.ndarray, q_ref: np.ndarray, emg_shape: np.ndarray,
    expm1_a: np.ndarray, emg_noise: np.ndarray, mixing_t: np.ndarray, sensor_noise: np.ndarray,
    angle_bias: np.ndarray, force_bias: np.ndarray,
    u: np.ndarray, a: np.ndarray, f_true: np.ndarray, emg: np.ndarray, angles: np.ndarray, f_meas: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested through ParticipantStream.step)
    """Steps 2-5 of :meth:`~myocollab.sim.participant.stream.ParticipantStream.step` after the
    sharing solve, for ``n`` samples: excitation noise, activation dynamics, the
    electromechanical delay, the produced force, EMG and sensor readings.

    State updated in place: ``motor`` (M,) (the motor-noise OU process, driven by
    ``draw[:M]``), ``u_prev``/``a_prev`` (M,) (excitation and activation at the end of the
    chunk), ``delay`` (emd, M) (the electromechanical delay line). Outputs (filled): ``u``,
    ``a`` (n, M); ``f_true`` (n, 3) N by Eq. 3 from the delayed activations with ``pinv_jt`` (3, 4) =
    ``J^{-T}`` (``sharing.force_map``), ``r`` (4, M) m, ``fa``/``fp`` (M,) N, ``tg`` (4,) N m; ``emg`` (n, C) mV;
    ``angles`` (n, 4) deg; ``f_meas`` (n, 3) N. ``emg_noise`` (n, M + C) and ``sensor_noise``
    (n, 10) are the rows of the session's noise banks. Same operations in the same order as
    the numpy code it replaced (BLAS products through ``np.dot``).
    """
    m = a_target.shape[0]
    c = math.sqrt(1 - rho_m * rho_m)
    u_target = np.empty(m)
    for j in range(m):
        motor[j] = rho_m * motor[j] + c * draw[j]
        u_target[j] = min(max(a_target[j] * (1.0 + motor_cv * motor[j]), 0.0), 1.0)
    # Activation dynamics, then the electromechanical delay.
    tau = np.empty(m)
    _time_constants_k(u_target, a_prev, tau_act_s, tau_deact_s, tau)
    _activation_k(a_prev, u_prev, u_target, tau, n, ramp_n, dt_s, u, a)
    u_prev[:] = u[n - 1]
    a_prev[:] = a[n - 1]
    emd = delay.shape[0]
    a_force = np.empty((n, m))
    if emd:
        full = np.empty((emd + n, m))
        full[:emd] = delay
        full[emd:] = a
        a_force[:] = full[:n]
        delay[:] = full[n:]
    else:
        a_force[:] = a
    # Eq. 3 per sample: F = J^{-T} (R (a * Fmax + Fp) - tau_g).
    pr = np.dot(pinv_jt, r)
    msc = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            msc[i, j] = a_force[i, j] * fa[j] + fp[j]
    ft = np.dot(msc, pr.T)
    ptg = np.dot(pinv_jt, tg)
    for i in range(n):
        for k in range(3):
            f_true[i, k] = ft[i, k] - ptg[k]
    # Sensors.
    gain = np.exp(np.dot(posture_gain, q - q_ref))
    env = np.empty((n, m))
    _envelope_k(u, emg_shape, expm1_a, env)
    _mix_k(env, emg_noise, mixing_t, gain, True, emg)
    inv_n = 1.0 / n
    for i in range(n):
        fr = (i + 1.0) * inv_n
        for k in range(4):
            angles[i, k] = (q_prev[k] * RAD2DEG + angle_bias[k]) + fr * ((q[k] - q_prev[k]) * RAD2DEG) + sensor_noise[i, k]
        for k in range(1, 4):
            angles[i, k] += sensor_noise[i, 3 + k]  # IMU drift
        for k in range(3):
            f_meas[i, k] = f_true[i, k] + force_bias[k] + sensor_noise[i, 7 + k]

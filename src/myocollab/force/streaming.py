"""Online force estimation from raw EMG chunks (a :class:`myocollab.interfaces.ForceSource`).

raw EMG chunk -> ``StreamingFeatures`` (Eq. 1-2 with carried filter state) -> ``StreamingDecimator``
to the model rate (angles decimated by the same rule) -> training-set normalisers -> a rolling,
edge-padded history of ``history_len`` steps -> the estimator's streaming step -> newtons.

For the neural models (their step is a :class:`~myocollab.force.nets.NumpyStep`) the whole chain
of a chunk runs in one compiled call, :func:`_chunk_update`, which calls the kernels of each
stage (features, history, network step); other models (FOS, ONNX) run the stages from Python.

Fed a whole recording in any chunking, the sequence of model-step outputs equals
``estimator.predict(recording).force`` (tested to 1e-5 N; in float64 the agreement is ~1e-12).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from myocollab.force.base import ForceEstimator
from myocollab.force.nets import NumpyStep, _net_step, _unpack_net
from myocollab.jit import kernel, pack_arrays, view1, view2
from myocollab.signals.features import _fused_chain

_F64 = np.dtype(np.float64)


class StreamingForceEstimator:
    """Causal, stateful force estimate for the online loop.

    Parameters
    ----------
    model : ForceEstimator
        A fitted (or loaded) estimator.
    fs_hz : float, optional
        Sample rate of the EMG that will be streamed, Hz. When given it must equal the rate the
        model was trained at (a ``ValueError`` names both); when omitted the caller vouches for it.
    fused : bool
        For the neural models, run each chunk in one compiled call (:func:`_chunk_update`; the
        default). False keeps the Python stage-by-stage path that FOS and ONNX models take: the
        same numbers, the reference the fused path is tested and benchmarked against.

    Notes
    -----
    Before the first model step completes (``decimation - 1`` EMG samples), :meth:`update`
    returns zeros: no force, so a controller reading it does not move.
    """

    def __init__(self, model: ForceEstimator, fs_hz: float | None = None, *, fused: bool = True):
        from myocollab.signals.features import StreamingDecimator, StreamingFeatures

        model._require_fitted()
        self.model = model
        self.spec = model.spec_
        if fs_hz is not None and float(fs_hz) != self.spec.fs_hz:
            raise ValueError(
                f"the stream is sampled at {float(fs_hz):g} Hz but the force model was trained at "
                f"{self.spec.fs_hz:g} Hz; resample the stream or recalibrate"
            )
        self._features = StreamingFeatures(self.spec.feature_config, self.spec.n_channels, self.spec.fs_hz)
        self._dec_e = StreamingDecimator(self.spec.decimation)
        self._dec_a = StreamingDecimator(self.spec.decimation)
        self._hist_len = model.history_len
        scalers = model.scalers_
        # the normalisers as (mean, scale) vectors, applied per model step in one compiled call
        self._mu_e, self._sd_e = scalers["features"].affine()
        self._mu_a, self._sd_a = scalers["angles"].affine()
        self._mu_f, self._sd_f = scalers["force"].affine()
        self._push: Any = _push_history  # compiled on first use; warm_up() binds the compiled ones
        self._finite: Any = _all_finite
        c, a, k = self.spec.n_channels, self.spec.n_angles, self.spec.n_forces
        self._c, self._a, self._k = c, a, k
        # rolling histories: features channel-major (C, L) (the stepper's lag layout; the model
        # gets its transpose, the (L, C) view of the protocol), angles (L, A)
        self._lag: np.ndarray = np.zeros((c, self._hist_len))
        self._ahist: np.ndarray = np.zeros((self._hist_len, a))
        self._no_steps = np.zeros((0, k))
        self._no_steps.setflags(write=False)
        # the neural models: the whole chunk in one compiled call (_chunk_update) on the stepper's
        # arrays, with the histories, the recurrent state (L, H), the scratch and the newest
        # estimate in one preallocated buffer, updated in place
        stepper = getattr(model, "stepper", None)
        self._net: NumpyStep | None = stepper if fused and isinstance(stepper, NumpyStep) else None
        self._chunk: Any = _chunk_update  # compiled on first use; warm_up() binds the compiled one
        if self._net is not None:
            net, hsz, n_layers = self._net, self._net.hidden, len(self._net.layers)
            flags, arrays = net.kernel_params()
            sos, period, b0, keep = self._features.kernel_constants
            # constant and mutable arrays as one buffer each (each array argument costs ~0.1 us
            # to pass); one layout table for both, the state's entries after the constants'
            const = (sos, self._mu_e, self._sd_e, self._mu_a, self._sd_a, self._mu_f, self._sd_f, *arrays)
            flat, layout = pack_arrays(const)
            state = (self._lag, self._ahist, np.zeros((n_layers, hsz)), np.zeros((n_layers, hsz)),
                     np.zeros(net.n_scratch + k), np.zeros(k))  # work: the step's scratch, the head's output
            self._buf, s_layout = pack_arrays(state)
            self._lag, self._ahist, self._hs, self._cs, self._work, self._last = (
                self._buf[o : o + v.size].reshape(v.shape) for o, v in zip(s_layout[:, 0], state, strict=True)
            )
            self._consts = (np.concatenate([layout, s_layout]), len(const), period, self.spec.decimation, b0, keep,
                            *flags)
            self._flat = flat
            self._fbuf = np.empty((64, c))  # the chunk's features; grown to the largest chunk seen
            self._obuf = np.empty((8, k))  # the estimates of update()'s chunks (and of step-less ones)
        self.reset()

    @property
    def n_forces(self) -> int:
        return self.spec.n_forces

    def reset(self) -> None:
        """Forget filter, decimator, history and recurrent state."""
        self._features.reset()
        for dec in (self._dec_e, self._dec_a):
            if hasattr(dec, "reset"):
                dec.reset()
        self._filled = False  # the first model step edge-pads the histories with its own row
        if self._net is not None:
            self._hs.fill(0.0)
            self._cs.fill(0.0)
            self._last.fill(0.0)  # a view into the state buffer, written by the kernel
            self._state: Any = None
        else:
            self._state = self.model.init_state()
            self._last = np.zeros(self.spec.n_forces)
        self.steps = 0

    def warm_up(self) -> None:
        """Run one model step on zeros, then :meth:`reset`: compiled kernels (features, history,
        LSTM cell, and for the neural models the whole-chunk kernel) are compiled or loaded from
        their cache now, not in the first cycle of an online loop."""
        stepper = getattr(self.model, "stepper", None)
        if stepper is not None and hasattr(stepper, "warm_up"):
            stepper.warm_up()
        self._features.warm_up()
        self._push = _push_history.compiled()
        self._finite = _all_finite.compiled()
        if self._net is not None:
            self._chunk = _chunk_update.compiled()
        q = self.spec.decimation
        self.update_all(np.zeros((q, self.spec.n_channels)), np.zeros((q, self.spec.n_angles)) if self.spec.n_angles else None)
        self.reset()

    def _fast_inputs(self, emg: Any, angles: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """``(emg, angles)`` as they are when both are C-contiguous float64 arrays of the model's
        shapes (``angles`` an empty (m, 0) array for models without angles), else None: the one
        test of both paths for skipping ``check_chunk``'s conversion."""
        if not (type(emg) is np.ndarray and emg.dtype == _F64 and emg.ndim == 2 and emg.shape[1] == self._c
                and emg.flags.carray):
            return None
        if not self._a:
            return emg, np.empty((emg.shape[0], 0))
        if (type(angles) is np.ndarray and angles.dtype == _F64 and angles.shape == (emg.shape[0], self._a)
                and angles.flags.carray):
            return emg, angles
        return None

    def _check(self, emg: np.ndarray, angles: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``spec.check_chunk`` with a fast path for float64 arrays of the right shapes (one
        compiled finiteness scan); anything else, or a non-finite value, goes through
        ``check_chunk`` itself, which converts or raises with its message."""
        fast = self._fast_inputs(emg, angles)
        if fast is not None and self._finite(*fast):
            return fast
        return self.spec.check_chunk(emg, angles)

    def update_all(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """Consume a chunk; return every model-step estimate it completed.

        Parameters
        ----------
        emg : ndarray, shape (m, C), EMG unit of training (mV)
        angles : ndarray, shape (m, A), degrees, or None for models without angles

        Returns
        -------
        ndarray, shape (j, K), N
            One row per model step completed in this chunk (j may be 0).

        Notes
        -----
        Per model step: the decimated feature and angle rows are normalised and shifted into
        the rolling histories by one compiled call (:func:`_push_history`: the normalisers'
        ``(x - mean) / scale`` and the shift, the same arithmetic as the numpy form), then the
        model's ``step_normalised`` runs; the outputs are de-normalised with the force
        normaliser's ``z * scale + mean``. Nothing else is allocated per call. For the neural
        models all of this, the features and the decimation included, is one compiled call
        (:func:`_chunk_update`; the same kernels in the same order, so the numbers are those of
        the stage-by-stage path).
        """
        if self._net is not None:
            return self._update_compiled(emg, angles, True)
        e, a = self._check(emg, angles)
        m = e.shape[0]
        if m == 0:
            return self._no_steps
        feats = self._features.process(e)
        e_dec = self._dec_e.process(feats)
        a_dec = self._dec_a.process(a)
        j = e_dec.shape[0]
        if j == 0:
            return self._no_steps
        out = np.empty((j, self._k))
        lag, ahist, push, model = self._lag, self._ahist, self._push, self.model
        mu_e, sd_e, mu_a, sd_a = self._mu_e, self._sd_e, self._mu_a, self._sd_a
        lag_t = lag.T  # (L, C) view: the layout of the step_normalised protocol
        state = self._state
        for i in range(j):
            push(lag, ahist, e_dec[i], a_dec[i], mu_e, sd_e, mu_a, sd_a, not self._filled)
            self._filled = True
            y, state = model.step_normalised(lag_t, ahist, state)
            out[i] = y
        self._state = state
        forces = out * self._sd_f + self._mu_f  # the force normaliser's inverse_transform
        self._last = forces[-1].copy()
        self.steps += j
        return forces

    def _update_compiled(self, emg: Any, angles: Any, fresh: bool) -> np.ndarray:
        """:meth:`update_all` of a neural model: shapes are checked here, everything else happens
        in one :func:`_chunk_update` call (which checks finiteness first and leaves every state
        untouched when a value is not; ``check_chunk`` then raises its message).

        The kernel is compiled (by :meth:`warm_up`) for aligned, writable, C-contiguous float64
        arrays; a chunk of another kind goes through ``check_chunk``'s conversion and is copied,
        so no input compiles a second version in the loop. ``fresh``: return the chunk's
        estimates in a new array (:meth:`update_all`); otherwise they go to a reused buffer and
        only ``_last`` is meant to be read (:meth:`update`), which saves an allocation per call.
        """
        fast = self._fast_inputs(emg, angles)
        e, a = fast if fast is not None else self._converted(emg, angles)
        m = e.shape[0]
        if m == 0:
            return self._no_steps
        dec = self._dec_e  # the angles follow the same rule (one counter suffices here)
        start = dec.start()
        j = len(range(start, m, dec.factor))
        if fresh and j:
            out = np.empty((j, self._k))
        else:
            out = self._obuf
            if out.shape[0] < j:
                out = self._obuf = np.empty((max(j, 2 * out.shape[0]), self._k))
        if self._fbuf.shape[0] < m:
            self._fbuf = np.empty((max(m, 2 * self._fbuf.shape[0]), self._c))
        fe = self._features
        pos = self._chunk(e, a, *fe.kernel_state(e), self._fbuf, start, not self._filled, out, self._buf, self._flat,
                          *self._consts)
        if pos == -2:  # a NaN/inf in the chunk: nothing was changed
            self.spec.check_chunk(emg, angles)  # raises, naming the sample and column
            raise ValueError("chunk holds a non-finite value; it was discarded and the state kept")
        fe.commit(pos)  # raises (state kept) when a feature overflowed to inf
        dec.advance(m)
        if j:
            self._filled = True
            self.steps += j
            return out if fresh else out[:j]
        return self._no_steps

    def _converted(self, emg: Any, angles: Any) -> tuple[np.ndarray, np.ndarray]:
        """``check_chunk`` (converts, or raises naming the problem), then C-contiguous copies."""
        e, a = self.spec.check_chunk(emg, angles)
        return np.require(e, _F64, ["C", "A", "W"]), np.require(a, _F64, ["C", "A", "W"])

    def update(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """ForceSource protocol: consume a chunk and return the newest estimate, shape (K,), N."""
        if self._net is not None:
            self._update_compiled(emg, angles, False)
        else:
            self.update_all(emg, angles)
        return self._last.copy()


@kernel
def _all_finite(e: np.ndarray, a: np.ndarray) -> bool:  # pragma: no cover - compiled by numba
    """Every value of ``e`` (m, C) and ``a`` (m, A) is finite."""
    for i in range(e.shape[0]):
        for k in range(e.shape[1]):
            if not np.isfinite(e[i, k]):
                return False
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            if not np.isfinite(a[i, k]):
                return False
    return True


@kernel
def _push_history(
    lag: np.ndarray,
    ahist: np.ndarray,
    e_row: np.ndarray,
    a_row: np.ndarray,
    mu_e: np.ndarray,
    sd_e: np.ndarray,
    mu_a: np.ndarray,
    sd_a: np.ndarray,
    fill: bool,
) -> None:  # pragma: no cover - compiled by numba (tested through streaming == batch)
    """Normalise one model-rate row and append it to the rolling histories, in place.

    ``lag`` (C, L) holds the normalised features channel-major, oldest first; ``ahist`` (L, A)
    the normalised angles. The new values are ``(e_row - mu_e) / sd_e`` and
    ``(a_row - mu_a) / sd_a`` (the normalisers' transform, same operations); with ``fill`` (the
    first step of a stream) every slot is set to them (edge padding), otherwise the histories
    shift by one and the new values take the last slot.
    """
    c, n = lag.shape
    for k in range(c):
        v = (e_row[k] - mu_e[k]) / sd_e[k]
        if fill:
            for t in range(n):
                lag[k, t] = v
        else:
            for t in range(n - 1):
                lag[k, t] = lag[k, t + 1]
            lag[k, n - 1] = v
    for k in range(ahist.shape[1]):
        v = (a_row[k] - mu_a[k]) / sd_a[k]
        if fill:
            for t in range(n):
                ahist[t, k] = v
        else:
            for t in range(n - 1):
                ahist[t, k] = ahist[t + 1, k]
            ahist[n - 1, k] = v


@kernel
def _chunk_update(
    e: np.ndarray,
    a: np.ndarray,
    st_in: np.ndarray,
    st_out: np.ndarray,
    pos: int,
    feats: np.ndarray,
    start: int,
    fill: bool,
    out: np.ndarray,
    buf: np.ndarray,
    flat: np.ndarray,
    layout: np.ndarray,
    ks: int,
    period: int,
    q: int,
    b0: float,
    keep: float,
    enc: int,
    use_mlp: bool,
    logit_relu: bool,
    act: int,
    with_ang: bool,
) -> int:  # pragma: no cover - compiled by numba (tested through streaming == batch)
    """A whole raw chunk of a neural model, in place: the stage kernels called in sequence.

    ``flat`` and the first ``ks`` rows of ``layout`` (:func:`~myocollab.jit.pack_arrays`) hold
    the constants: the denoiser's ``sos``, the normalisers ``mu_e, sd_e, mu_a, sd_a, mu_f,
    sd_f`` and the network's arrays (:meth:`NumpyStep.kernel_params`; ``enc ... with_ang`` are
    its flags); ``buf`` and the rows from ``ks`` on the mutable state: the histories ``lag``
    (C, L) and ``ahist`` (L, A), the recurrent state ``hs``/``cs`` (L, H), the scratch ``work``
    (:func:`~myocollab.force.nets._net_step`'s scratch, then the head's output) and ``last`` (K,).

    1. :func:`_all_finite` on ``e`` (m, C) and ``a`` (m, A): if a value is not finite, return -2
       before anything is written.
    2. ``_fused_chain`` (features, Eq. 1-2) from ``st_in`` into ``st_out`` and ``feats[:m]``; its
       return value (the new stream position, or -1 for a non-finite feature, then nothing
       else is written) is returned, for ``StreamingFeatures.commit``.
    3. For the decimated rows ``start, start + q, ... < m`` (``StreamingDecimator``'s rule):
       :func:`_push_history` (normalise, shift; ``fill`` edge-pads at the first step of a
       stream), :func:`~myocollab.force.nets._net_step` on ``lag`` and the newest normalised
       angles ``ahist[-1]`` with ``hs``/``cs`` updated in place, then row ``i`` of ``out``
       (j, K) = ``y * sd_f + mu_f`` (the force normaliser's inverse); ``last`` receives the
       last row when there is one.
    """
    if not _all_finite(e, a):
        return -2
    pos = _fused_chain(e, view2(flat, layout, 0), st_in, st_out, pos, period, b0, keep, feats)
    if pos < 0:
        return pos
    mu_e, sd_e = view1(flat, layout, 1), view1(flat, layout, 2)
    mu_a, sd_a = view1(flat, layout, 3), view1(flat, layout, 4)
    mu_f, sd_f = view1(flat, layout, 5), view1(flat, layout, 6)
    net = _unpack_net(flat, layout, 7)
    lag, ahist = view2(buf, layout, ks), view2(buf, layout, ks + 1)
    hs, cs = view2(buf, layout, ks + 2), view2(buf, layout, ks + 3)
    work, last = view1(buf, layout, ks + 4), view1(buf, layout, ks + 5)
    k_out = last.shape[0]
    scratch, y = work[: work.shape[0] - k_out], work[work.shape[0] - k_out :]
    n = ahist.shape[0]
    i = 0
    for r in range(start, e.shape[0], q):
        _push_history(lag, ahist, feats[r], a[r], mu_e, sd_e, mu_a, sd_a, fill and i == 0)
        _net_step(lag, ahist[n - 1], enc, use_mlp, logit_relu, act, with_ang, *net, hs, cs, scratch, y)
        for k in range(k_out):
            out[i, k] = y[k] * sd_f[k] + mu_f[k]
            last[k] = out[i, k]
        i += 1
    return pos


def streaming_factory(
    path: str | os.PathLike[str], fs_hz: float | None = None
) -> Callable[[], StreamingForceEstimator]:
    """Load the model at ``path`` once and return a factory of fresh streaming estimators.

    ``fs_hz``: the stream's EMG rate, checked against the model's (see
    :class:`StreamingForceEstimator`) here, once.

    Each call of the factory gives an estimator with its own filter and recurrent state over the
    one loaded model (its weights are read-only in the step), e.g. one per environment.

    Raises
    ------
    myocollab.force.io.ModelFileError
        When ``path`` is not a readable model folder (raised here, before any factory call).
    """
    from myocollab.force.io import load_model

    model = load_model(path)
    StreamingForceEstimator(model, fs_hz)  # refuse a rate mismatch now, not at the first call
    return lambda: StreamingForceEstimator(model, fs_hz)

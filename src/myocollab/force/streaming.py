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

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from myocollab.force.base import ForceEstimator
from myocollab.force.nets import NumpyStep, _net_step, _unpack_net
from myocollab.jit import BufferViews, kernel, pack_arrays, view1, view2, view3
from myocollab.signals.features import _fused_chain

_F64 = np.dtype(np.float64)
# the chunk kernel's int64 block (one per estimator): constants, then the counters it updates
_I_KS, _I_PERIOD, _I_Q = 0, 1, 2  # first state entry of the layout; features' period; decimation
_I_FLAGS = 3  # 3-7: the network's flags (enc, use_mlp, logit_relu, act, with_ang)
_I_PARITY, _I_POS, _I_PHASE, _I_FILLED, _I_STEPS = 8, 9, 10, 11, 12
_N_INTS = 13


class StreamingForceEstimator(BufferViews):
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
        # arrays, with the histories, the recurrent state (L, H), the scratch, the newest estimate
        # and the features' filter state in one preallocated buffer, and the counters (feature
        # stream position, decimation phase, steps) in one int64 array, both updated in place
        stepper = getattr(model, "stepper", None)
        self._net: NumpyStep | None = stepper if fused and isinstance(stepper, NumpyStep) else None
        self._chunk: Any = _chunk_update  # compiled on first use; warm_up() binds the compiled one
        self._steps = 0  # the stage-by-stage path's count (the fused path's is in its int64 block)
        if self._net is not None:
            net, hsz, n_layers = self._net, self._net.hidden, len(self._net.layers)
            flags, vecs, self._mats, n_layout = net.packed_params()  # the weight matrices: the model's, shared
            sos, period, b0, keep = self._features.kernel_constants
            f_st = self._features.kernel_state(np.zeros((1, c)))[0]  # (C, width): the (fresh) features' state
            # the float64 constants and the mutable state as one buffer (each array argument costs
            # ~0.14 us to pass), one layout table for it and the matrices: the constants' entries,
            # the network's (NumpyStep.packed_params: its vectors here, its matrices in _mats), the state's
            const = (sos, self._mu_e, self._sd_e, self._mu_a, self._sd_a, self._mu_f, self._sd_f, np.array([b0, keep]))
            c_flat, c_layout = pack_arrays(const)
            state = (self._lag, self._ahist, np.zeros((n_layers, hsz)), np.zeros((n_layers, hsz)),
                     np.zeros(net.n_scratch + k), np.zeros(k),  # work: the step's scratch, the head's output
                     np.zeros((2, *f_st.shape)))  # the features' state and its spare (_fused_chain's in/out)
            s_flat, s_layout = pack_arrays(state)
            n_layout = n_layout.copy()
            is_vec = np.ones(len(n_layout), dtype=bool)
            is_vec[list(NumpyStep._MATRICES)] = False
            n_layout[is_vec, 0] += c_flat.size
            s_layout[:, 0] += c_flat.size + vecs.size
            self._buf = np.concatenate([c_flat, vecs, s_flat])
            self._layout = np.concatenate([c_layout, n_layout, s_layout])
            self._ints = np.zeros(_N_INTS, dtype=np.int64)
            self._ints[[_I_KS, _I_PERIOD, _I_Q]] = len(const) + len(n_layout), period, self.spec.decimation
            self._bind_views()
            self._ints[_I_FLAGS : _I_FLAGS + 5] = flags
            self._fbuf = np.empty((64, c))  # the chunk's features; grown to the largest chunk seen
            self._out0 = np.empty((0, k))  # update(): no rows wanted, only the newest estimate
            self._noang = np.empty((0, 0))  # models without angles: an (m, 0) array, kept for the last m
        self.reset()

    #: The fused path's state arrays: views into ``_buf`` (rows ``ks, ks + 1, ...`` of ``_layout``), with their ranks.
    _STATE_VIEWS = (("_lag", 2), ("_ahist", 2), ("_hs", 2), ("_cs", 2), ("_work", 1), ("_last", 1), ("_fst", 3))
    _hs: np.ndarray
    _cs: np.ndarray
    _work: np.ndarray
    _last: np.ndarray
    _fst: np.ndarray

    def _bind_views(self) -> None:
        """Set the fused path's state arrays (:attr:`_STATE_VIEWS`) as views into ``_buf``, the
        buffer the chunk kernel writes (also after a copy, from :meth:`BufferViews.__setstate__`:
        a copied view would own its memory); nothing on the stage-by-stage path."""
        if self._net is None:
            return
        ks = int(self._ints[_I_KS])
        for i, (name, ndim) in enumerate(self._STATE_VIEWS):
            off, *shape = (int(v) for v in self._layout[ks + i])
            setattr(self, name, self._buf[off : off + math.prod(shape)].reshape(shape[3 - ndim :]))

    def __getstate__(self) -> dict[str, Any]:
        """For ``copy.deepcopy`` (and pickling): the fused path's state views are left out and
        rebuilt on the copy's own buffer by :meth:`BufferViews.__setstate__`, so the copy's
        kernel, ``reset`` and ``update`` act on one state, independent of the original's."""
        d = self.__dict__.copy()
        if self._net is not None:
            for name, _ in self._STATE_VIEWS:
                del d[name]
        return d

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
            self._ints[_I_PARITY:] = 0  # feature position, decimation phase, filled, steps
            self._started = False  # the first chunk of a stream sets the features' initial state
            self._state: Any = None
        else:
            self._state = self.model.init_state()
            self._last = np.zeros(self.spec.n_forces)
        self._steps = 0

    @property
    def steps(self) -> int:
        """Model steps completed since the last :meth:`reset`."""
        return int(self._ints[_I_STEPS]) if self._net is not None else self._steps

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
        shapes (``angles`` an empty (m, 0) array for models without angles), else None: the
        stage-by-stage path's test for skipping ``check_chunk``'s conversion (the fused path
        tests only the types inline and leaves shapes and finiteness to its kernel)."""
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
        self._steps += j
        return forces

    def _update_compiled(self, emg: Any, angles: Any, fresh: bool) -> np.ndarray:
        """:meth:`update_all` of a neural model (``fresh``: the chunk's estimates in a new array),
        or :meth:`update`'s step (not ``fresh``: no rows are written, only the newest estimate
        ``_last``, which saves an allocation per call): one :func:`_chunk_update` call, which
        checks shapes and finiteness first and leaves every state untouched when they fail
        (``check_chunk`` then raises its message). The first chunk of a stream goes through
        ``check_chunk`` before the call, and sets the features' initial state
        (``StreamingFeatures.kernel_state``: the denoiser's steady state for its first sample).

        The kernel is compiled (by :meth:`warm_up`) for aligned, writable, C-contiguous float64
        arrays; a chunk of another kind goes through ``check_chunk``'s conversion and is copied,
        so no input compiles a second version in the loop.
        """
        if type(emg) is np.ndarray and emg.dtype is _F64 and emg.ndim == 2 and emg.flags.carray:
            e = emg
            if not self._a:
                a = self._noang if self._noang.shape[0] == e.shape[0] else self._no_angles(e.shape[0])
            elif type(angles) is np.ndarray and angles.dtype is _F64 and angles.ndim == 2 and angles.flags.carray:
                a = angles
            else:
                e, a = self._converted(emg, angles)
        else:
            e, a = self._converted(emg, angles)
        if fresh:
            ints, q = self._ints, self.spec.decimation
            j = len(range((q - 1 - int(ints[_I_PHASE])) % q, e.shape[0], q))  # the decimator's rule
            out = np.empty((j, self._k)) if j else self._out0
        else:
            out = self._out0
        if self._started:
            got = self._chunk(e, a, out, self._fbuf, self._buf, self._mats, self._layout, self._ints)
            if got >= 0:
                return out if out.shape[0] else self._no_steps
        else:  # the first chunk of a stream: the features' initial (steady) state for e[0]
            self.spec.check_chunk(emg, angles)  # once per stream: a bad first chunk raises its message here
            if e.shape[0] == 0:
                return self._no_steps
            self._fst[self._ints[_I_PARITY]] = self._features.kernel_state(e)[0]
            got = self._chunk(e, a, out, self._fbuf, self._buf, self._mats, self._layout, self._ints)
        while got == -3:  # a longer chunk than any before: grow the feature buffer, then again
            self._fbuf = np.empty((max(e.shape[0], 2 * self._fbuf.shape[0]), self._c))
            got = self._chunk(e, a, out, self._fbuf, self._buf, self._mats, self._layout, self._ints)
        if got == -1:
            self._features.commit(-1)  # raises its message (a feature overflowed); the state is kept
        if got < 0:  # a shape or a NaN/inf: nothing was changed
            self.spec.check_chunk(emg, angles)  # raises, naming the shape, or the sample and column
            raise ValueError("chunk refused (shape or non-finite value); it was discarded and the state kept")
        self._started = True
        return out if out.shape[0] else self._no_steps

    def _no_angles(self, m: int) -> np.ndarray:
        """An (m, 0) array for a model without angles (kept: the next chunk is usually as long)."""
        self._noang = np.empty((m, 0))
        return self._noang

    def _converted(self, emg: Any, angles: Any) -> tuple[np.ndarray, np.ndarray]:
        """``check_chunk`` (converts, or raises naming the problem), then C-contiguous copies."""
        e, a = self.spec.check_chunk(emg, angles)
        return np.require(e, _F64, ["C", "A", "W"]), np.require(a, _F64, ["C", "A", "W"])

    def update(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """ForceSource protocol: consume a chunk and return the newest estimate, shape (K,), N
        (a new array, the caller's to keep)."""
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
    out: np.ndarray,
    feats: np.ndarray,
    buf: np.ndarray,
    mats: np.ndarray,
    layout: np.ndarray,
    ints: np.ndarray,
) -> int:  # pragma: no cover - compiled by numba (tested through streaming == batch)
    """A whole raw chunk of a neural model, in place: the stage kernels called in sequence.

    ``buf`` and the first ``ks = ints[0]`` rows of ``layout`` (:func:`~myocollab.jit.pack_arrays`
    rows) hold the constants: the denoiser's ``sos``, the normalisers ``mu_e, sd_e, mu_a, sd_a,
    mu_f, sd_f``, the low-pass weights ``(b0, keep)``, then the network's arrays from row 8
    (:meth:`NumpyStep.packed_params`: its matrices in ``mats``, float32 or float64, the rest in
    ``buf``); ``buf`` and the rows from ``ks`` on hold the mutable state: the
    histories ``lag`` (C, L) and ``ahist`` (L, A), the recurrent state ``hs``/``cs`` (L, H), the
    scratch ``work`` (:func:`~myocollab.force.nets._net_step`'s scratch, then the head's output),
    ``last`` (K,) and ``fst`` (2, C, width), the features' state and its spare. ``ints``
    (int64): ``ks``, the features' recomputation period, the decimation ``q``, the network's five
    flags, then the counters: which ``fst`` slot is current, the features' stream position, the
    decimation phase (samples seen, modulo ``q``), whether a step was made, the steps made.

    1. Refuse, before anything is written: -4 when ``e`` is not (m, C) or ``a`` not (m, A);
       -3 when ``feats`` has fewer than m rows (the caller grows it and calls again); -2 when a
       value of ``e`` or ``a`` is not finite (:func:`_all_finite`).
    2. ``_fused_chain`` (features, Eq. 1-2) from the current ``fst`` slot into the spare and
       ``feats[:m]``; -1 when a feature is not finite (nothing else is written), else the spare
       becomes current and the position is stored.
    3. For the decimated rows ``start, start + q, ... < m`` (``StreamingDecimator``'s rule, from
       the phase): :func:`_push_history` (normalise, shift; the first step of a stream
       edge-pads), :func:`~myocollab.force.nets._net_step` on ``lag`` and the newest normalised
       angles ``ahist[-1]`` with ``hs``/``cs`` updated in place, then ``y * sd_f + mu_f`` (the
       force normaliser's inverse) into ``last`` and, while ``out`` (rows, K) has rows, into
       row ``i`` of ``out``.

    Returns the number of model steps made (>= 0), or the negative code of step 1 or 2.
    """
    ks = ints[_I_KS]
    lag, ahist = view2(buf, layout, ks), view2(buf, layout, ks + 1)
    c, n = lag.shape
    m = e.shape[0]
    if e.shape[1] != c or a.shape[0] != m or a.shape[1] != ahist.shape[1]:
        return -4
    if m == 0:
        return 0
    if feats.shape[0] < m or feats.shape[1] != c:
        return -3
    if not _all_finite(e, a):
        return -2
    fst, cur = view3(buf, layout, ks + 6), ints[_I_PARITY]
    lpf = view1(buf, layout, 7)
    pos = _fused_chain(e, view2(buf, layout, 0), fst[cur], fst[1 - cur], ints[_I_POS], ints[_I_PERIOD], lpf[0], lpf[1],
                       feats)
    if pos < 0:
        return -1
    ints[_I_PARITY], ints[_I_POS] = 1 - cur, pos
    mu_e, sd_e = view1(buf, layout, 1), view1(buf, layout, 2)
    mu_a, sd_a = view1(buf, layout, 3), view1(buf, layout, 4)
    mu_f, sd_f = view1(buf, layout, 5), view1(buf, layout, 6)
    hs, cs = view2(buf, layout, ks + 2), view2(buf, layout, ks + 3)
    work, last = view1(buf, layout, ks + 4), view1(buf, layout, ks + 5)
    k_out = last.shape[0]
    scratch, y = work[: work.shape[0] - k_out], work[work.shape[0] - k_out :]
    q, phase = ints[_I_Q], ints[_I_PHASE]
    ints[_I_PHASE] = (phase + m) % q
    fl = ints[_I_FLAGS : _I_FLAGS + 5]
    enc, use_mlp, logit_relu, act, with_ang = fl[0], fl[1] != 0, fl[2] != 0, fl[3], fl[4] != 0
    net = _unpack_net(buf, mats, layout, 8)
    fill = ints[_I_FILLED] == 0
    i = 0
    for r in range((q - 1 - phase) % q, m, q):
        _push_history(lag, ahist, feats[r], a[r], mu_e, sd_e, mu_a, sd_a, fill and i == 0)
        _net_step(lag, ahist[n - 1], enc, use_mlp, logit_relu, act, with_ang, *net, hs, cs, scratch, y)
        for k in range(k_out):
            last[k] = y[k] * sd_f[k] + mu_f[k]
        if i < out.shape[0]:
            for k in range(k_out):
                out[i, k] = last[k]
        i += 1
    if i:
        ints[_I_FILLED] = 1
        ints[_I_STEPS] += i
    return i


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

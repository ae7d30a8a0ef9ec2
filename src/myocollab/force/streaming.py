"""Online force estimation from raw EMG chunks (a :class:`myocollab.interfaces.ForceSource`).

raw EMG chunk -> ``StreamingFeatures`` (Eq. 1-2 with carried filter state) -> ``StreamingDecimator``
to the model rate (angles decimated by the same rule) -> training-set normalisers -> a rolling,
edge-padded history of ``history_len`` steps -> the estimator's streaming step -> newtons.

Fed a whole recording in any chunking, the sequence of model-step outputs equals
``estimator.predict(recording).force`` (tested to 1e-5 N; in float64 the agreement is ~1e-12).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from myocollab.force.base import ForceEstimator


class StreamingForceEstimator:
    """Causal, stateful force estimate for the online loop.

    Parameters
    ----------
    model : ForceEstimator
        A fitted (or loaded) estimator.
    fs_hz : float, optional
        Sample rate of the EMG that will be streamed, Hz. When given it must equal the rate the
        model was trained at (a ``ValueError`` names both); when omitted the caller vouches for it.

    Notes
    -----
    Before the first model step completes (``decimation - 1`` EMG samples), :meth:`update`
    returns zeros: no force, so a controller reading it does not move.
    """

    def __init__(self, model: ForceEstimator, fs_hz: float | None = None):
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
        self._e_hist: np.ndarray | None = None
        self._a_hist: np.ndarray | None = None
        self._state: Any = self.model.init_state()
        self._last = np.zeros(self.spec.n_forces)
        self.steps = 0

    def warm_up(self) -> None:
        """Run one model step on zeros, then :meth:`reset`: compiled kernels (features, LSTM cell)
        are compiled or loaded from their cache now, not in the first cycle of an online loop."""
        stepper = getattr(self.model, "stepper", None)
        if stepper is not None and hasattr(stepper, "warm_up"):
            stepper.warm_up()
        q = self.spec.decimation
        self.update_all(np.zeros((q, self.spec.n_channels)), np.zeros((q, self.spec.n_angles)) if self.spec.n_angles else None)
        self.reset()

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
        """
        e, a = self.spec.check_chunk(emg, angles)
        if e.shape[0] == 0:
            return np.zeros((0, self.spec.n_forces))
        feats = np.asarray(self._features.process(e), dtype=np.float64)
        e_dec = np.asarray(self._dec_e.process(feats), dtype=np.float64).reshape(-1, self.spec.n_channels)
        if self.spec.n_angles:
            a_dec = np.asarray(self._dec_a.process(a), dtype=np.float64).reshape(-1, self.spec.n_angles)
        else:
            self._dec_a.process(np.zeros((e.shape[0], 1)))
            a_dec = np.zeros((e_dec.shape[0], 0))
        j = e_dec.shape[0]
        if j == 0:
            return np.zeros((0, self.spec.n_forces))
        en = self.model.scalers_["features"].transform(e_dec)
        an = self.model.scalers_["angles"].transform(a_dec)
        out = np.empty((j, self.spec.n_forces))
        for i in range(j):
            if self._e_hist is None or self._a_hist is None:
                self._e_hist = np.repeat(en[i : i + 1], self._hist_len, axis=0)
                self._a_hist = np.repeat(an[i : i + 1], self._hist_len, axis=0)
            else:
                # shift in place (np.roll allocates and costs ~70 us per call at this size)
                self._e_hist[:-1] = self._e_hist[1:]
                self._e_hist[-1] = en[i]
                self._a_hist[:-1] = self._a_hist[1:]
                self._a_hist[-1] = an[i]
            y, self._state = self.model.step_normalised(self._e_hist, self._a_hist, self._state)
            out[i] = y
        forces = self.model.scalers_["force"].inverse(out)
        self._last = forces[-1].copy()
        self.steps += j
        return forces

    def update(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """ForceSource protocol: consume a chunk and return the newest estimate, shape (K,), N."""
        self.update_all(emg, angles)
        return self._last.copy()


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

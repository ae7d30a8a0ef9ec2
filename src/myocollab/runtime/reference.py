"""Live session re-reference: the reference movement at the start of a run, and the force
source that reads the new electrodes on the calibration's amplitude scale.

Offline (``force evaluate/compare --rereference-s S``) the first ``S`` s of a new session are the
standard reference movement; :class:`~myocollab.signals.rereference.SessionReference` compares
their amplitude statistic with the calibration's (stored with the model) and divides every
feature of the session by the per-channel gain ``g_c``. Live, the same happens in two steps:

1. :func:`record_reference` pulls the streams for ``S`` s while the robot stands still (the
   participant performs the reference movement) and :func:`reference_gains` computes the gains
   with the model's own :meth:`~myocollab.force.base.ForceEstimator.session_gains`;
2. :class:`ReferencedForceSource` divides each incoming EMG channel by ``g_c`` before the
   streaming estimator. The feature chain (optional linear denoiser, moving RMS, first-order
   low-pass; Eq. 1-2) is positively homogeneous in the EMG amplitude, so features of ``x / g``
   equal features of ``x`` divided by ``g`` up to rounding: the live estimate equals the offline
   re-referenced one (tested against ``predict(rec, rereference_s=S)``).

The gains go into the run's configuration (``force.session_gains``), hence into the session
log, so a replay applies the same gains.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from myocollab.data.recording import Recording
from myocollab.interfaces import ForceSource
from myocollab.runtime.clock import Clock
from myocollab.runtime.config import positive_gains
from myocollab.runtime.sources import InputGuard, SampleHold, SampleSource

log = logging.getLogger("myocollab.runtime")

__all__ = ["ReferencedForceSource", "check_gains", "record_reference", "reference_gains"]


def check_gains(gains: Any, n_channels: int, what: str = "force.session_gains") -> np.ndarray:
    """``gains`` as a float64 array of ``n_channels`` finite values > 0.

    Raises
    ------
    ValueError
        Naming ``what``, the expected and the given count, or the first bad value and its channel.
    """
    g = np.array(positive_gains(np.asarray(gains, dtype=np.float64).reshape(-1), what))
    if g.shape[0] != n_channels:
        raise ValueError(f"{what}: {g.shape[0]} gain(s) given but the force model has {n_channels} EMG channel(s)")
    return g


class ReferencedForceSource:
    """A :class:`~myocollab.interfaces.ForceSource` that re-references the EMG before ``inner``.

    Parameters
    ----------
    inner : ForceSource
        The streaming estimator (``force.streaming.StreamingForceEstimator``).
    gains : array_like, shape (C,)
        Electrode gain per EMG channel of this session against the calibration (> 0); each
        incoming EMG sample is divided by it.
    n_channels : int, optional
        The EMG channels ``inner`` reads (a seed ensemble: its members'); default: those of
        ``inner.model``, else as many as ``gains`` has.
    """

    def __init__(self, inner: ForceSource, gains: Any, n_channels: int | None = None) -> None:
        spec = getattr(getattr(inner, "model", None), "spec_", None)
        n = n_channels if n_channels is not None else spec.n_channels if spec is not None else int(np.size(gains))
        self.inner = inner
        self.gains = check_gains(gains, n)
        self.gains.setflags(write=False)

    @property
    def model(self) -> Any:
        """The inner estimator's model (rig and rate checks look at it)."""
        return getattr(self.inner, "model", None)

    def reset(self) -> None:
        self.inner.reset()

    def warm_up(self) -> None:
        warm = getattr(self.inner, "warm_up", None)
        if callable(warm):
            warm()

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        """``inner.update(emg / gains, angles)``; ``emg`` (m, C) mV, returns the force (3,) N."""
        return self.inner.update(np.asarray(emg, dtype=np.float64) / self.gains, angles)


def record_reference(
    emg: SampleSource,
    angles: SampleSource | None,
    clock: Clock,
    seconds: float,
    fs_hz: float,
    *,
    emg_names: tuple[str, ...] = (),
    angle_names: tuple[str, ...] = (),
    timeout_s: float | None = None,
    poll_s: float = 0.01,
    margin_s: float = 0.1,
    progress: Any = None,
) -> Recording:
    """Pull ``seconds`` of EMG (and the angles, sample-and-hold aligned) from the live streams.

    The robot must stand still meanwhile (the caller stops it); the participant performs the
    standard reference movement. Samples are vetted by an :class:`InputGuard` (non-finite and
    out-of-order rows dropped). Bounded in time: ``timeout_s`` (default ``seconds + 5``).

    Parameters
    ----------
    emg, angles : SampleSource
        The run's inlets (angles None for a model without angles).
    clock : Clock
        The loop's clock (``sleep_until`` between polls).
    seconds : float
        Length of the reference movement, s (> 0).
    fs_hz : float
        Nominal EMG rate, Hz; ``round((seconds + margin_s) * fs_hz)`` samples are collected
        (the statistic uses the first ``seconds``; the margin makes the window shorter than the
        recording, as :func:`~myocollab.signals.rereference.reference_window` requires).
    emg_names, angle_names : tuple of str
        Column names given to the returned recording (the model's).
    progress : callable, optional
        Called as ``progress(fraction)`` after each poll.

    Returns
    -------
    Recording
        ``round((seconds + margin_s) * fs_hz)`` samples, ``t`` from 0 at the rate ``fs_hz``.

    Raises
    ------
    ValueError
        For ``seconds`` <= 0.
    TimeoutError
        When fewer samples than needed arrived within ``timeout_s`` (both counts named).
    """
    if not seconds > 0:
        raise ValueError(f"the reference movement must last > 0 s, got {seconds}")
    need = int(round((seconds + margin_s) * fs_hz))
    limit = seconds + margin_s + 5.0 if timeout_s is None else float(timeout_s)
    g_emg = InputGuard(f"emg:{emg.name}", emg.n_channels)
    hold = SampleHold(angles.n_channels) if angles is not None else None
    g_ang = InputGuard(f"angles:{angles.name}", angles.n_channels) if angles is not None else None
    xs: list[np.ndarray] = []
    ts: list[np.ndarray] = []
    got = 0
    t0 = clock.now()
    t_poll = t0
    while got < need:
        if clock.now() - t0 > limit:
            raise TimeoutError(
                f"reference movement: {got} of {need} EMG samples ({seconds:g} s at {fs_hz:g} Hz) arrived "
                f"within {limit:g} s from stream '{emg.name}'"
            )
        t_poll += poll_s
        clock.sleep_until(t_poll)
        r = g_emg.check(emg.pull())
        if hold is not None and angles is not None and g_ang is not None:
            hold.push(g_ang.check(angles.pull()))
        if r.fresh:
            xs.append(r.samples)
            ts.append(r.timestamps)
            got += r.samples.shape[0]
        if progress is not None:
            progress(min(got / need, 1.0))
    x = np.concatenate(xs)[:need]
    t_stamp = np.concatenate(ts)[:need]
    ang = None
    if hold is not None:
        if not hold.started:
            raise TimeoutError(f"reference movement: no joint-angle sample arrived from stream '{angles.name}'"
                               if angles is not None else "reference movement: no joint-angle sample")
        ang = hold.align(t_stamp)
    log.info("reference movement: %d samples in %.2f s", need, clock.now() - t0)
    return Recording(
        t=np.arange(need) / fs_hz,
        emg=x,
        fs_hz=float(fs_hz),
        angles=ang,
        emg_names=tuple(emg_names),
        angle_names=tuple(angle_names) if ang is not None else (),
        meta={"source": "live reference movement"},
    )


def reference_gains(model: Any, rec: Recording, reference_s: float) -> np.ndarray:
    """Per-channel gains (C,) of the live reference ``rec`` against the model's calibration.

    The model must carry the calibration's reference statistic
    (:meth:`~myocollab.force.base.ForceEstimator.fit_session_reference`, ``force train
    --rereference-s S``); the statistic is the model's own (``SessionReference``).
    """
    from myocollab.force.pipeline import model_rate_inputs

    mi = model_rate_inputs(rec, model.spec_)
    return np.asarray(model.session_gains(mi, float(reference_s), "the live reference movement"), dtype=np.float64)

"""A seed ensemble of calibrated force models in the loop: a documented estimated-path deviation (issue 12).

Not in the paper (one AGA-TGNN per participant). On the estimated path the force model's error
near the hole is mostly a slow, model-specific wander of 1-2 N (``docs/results/force_estimated_path.md``);
K models trained on the same calibration session with different seeds disagree in it, so their
per-cycle mean has a smaller one. Cost: K trainings at calibration (the issue's target is <= 60 s
for ONE AGA-TGNN) and K streaming steps per control cycle.

:class:`MeanForceSource` is a :class:`myocollab.interfaces.ForceSource` whose estimate is the mean
of its members' (each keeps its own filter and recurrent state, fed the same chunks);
:func:`ensemble_factory` builds one per environment from saved model folders.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["MeanForceSource", "ensemble_factory"]


class MeanForceSource:
    """The per-cycle mean of several force sources' estimates (a ForceSource).

    Parameters
    ----------
    sources : sequence of ForceSource
        At least one; each returns the same number K of force components, N.
    """

    def __init__(self, sources: Sequence[Any]) -> None:
        if len(sources) < 1:
            raise ValueError("MeanForceSource needs at least one force source")
        self.sources = list(sources)

    def reset(self) -> None:
        """Reset every member (start of a trial)."""
        for s in self.sources:
            s.reset()

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        """Feed ``emg`` (m, C) mV and ``angles`` (m, A) deg to every member; the mean estimate (K,) N."""
        outs = [np.asarray(s.update(emg, angles), dtype=np.float64).reshape(-1) for s in self.sources]
        if len({o.shape for o in outs}) != 1:
            raise ValueError(f"MeanForceSource: the members return different shapes {[o.shape for o in outs]}")
        return np.mean(outs, axis=0)


def ensemble_factory(paths: Sequence[str | os.PathLike[str]], fs_hz: float | None = None) -> Callable[[], Any]:
    """A factory of :class:`MeanForceSource` over the saved models at ``paths`` (each loaded once).

    One path gives the plain streaming factory (the paper's single model, the same numbers).
    The models must share the input spec (EMG channels, angles, rate, force components): a
    ``ValueError`` names the first one that differs.
    """
    from myocollab.force.io import load_model
    from myocollab.force.streaming import StreamingForceEstimator, streaming_factory

    if len(paths) < 1:
        raise ValueError("ensemble_factory: no model path given")
    if len(paths) == 1:
        return streaming_factory(paths[0], fs_hz=fs_hz)
    models = [load_model(p) for p in paths]
    ref = models[0].spec_

    def key(spec: Any) -> tuple[Any, ...]:
        return (tuple(spec.emg_names), tuple(spec.angle_names), tuple(spec.force_names), float(spec.fs_hz))

    for p, m in zip(paths[1:], models[1:], strict=True):
        if key(m.spec_) != key(ref):
            raise ValueError(f"ensemble_factory: {p} has inputs {key(m.spec_)}, {paths[0]} has {key(ref)}; "
                             "an ensemble needs models of one calibration rig")
    for m in models:
        StreamingForceEstimator(m, fs_hz)  # refuse a rate mismatch now, not at the first call
    return lambda: MeanForceSource([StreamingForceEstimator(m, fs_hz) for m in models])

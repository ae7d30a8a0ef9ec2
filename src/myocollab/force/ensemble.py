"""A seed ensemble of calibrated force models: a documented estimated-path deviation (issue 12).

Not in the paper (one AGA-TGNN per participant). On the estimated path the force model's error
near the hole is mostly a slow, model-specific wander of 1-2 N (``docs/results/force_estimated_path.md``);
K models trained on the same calibration session with different seeds disagree in it, so their
per-cycle mean has a smaller one. Cost: K trainings at calibration (the issue's target is <= 60 s
for ONE AGA-TGNN) and K streaming steps per control cycle.

The one place of the ensemble, used offline (``assembly compare --force-model A,B,C``) and online
(``[force] model_path = "A,B,C"`` of the runtime, ``runtime run --model A,B,C``):

* :class:`MeanForceSource` is a :class:`myocollab.interfaces.ForceSource` whose estimate is the
  mean of its members' (each keeps its own filter and recurrent state, fed the same chunks);
* :func:`load_members` loads the saved models of one ensemble and refuses members of other inputs;
* :func:`ensemble_factory` builds one source per environment from saved model folders.

The calibration training of further members (``fit_seed_members``, ``assembly compare
--calibration-seeds K``) stays in :mod:`myocollab.experiments.force_ensemble`, which re-exports
:class:`MeanForceSource` and :func:`ensemble_factory` for the offline callers.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from myocollab.force.residual import SumForceSource

__all__ = ["MeanForceSource", "ensemble_factory", "load_members"]


class MeanForceSource(SumForceSource):
    """The per-cycle mean of several force sources' estimates (a ForceSource).

    :class:`~myocollab.force.residual.SumForceSource` (reset, warm-up, ``update`` and
    ``update_all``, the shape check) with the mean in place of the sum.

    Parameters
    ----------
    sources : sequence of ForceSource
        At least one; each returns the same number K of force components, N.
    """

    def _reduce(self, outs: list[np.ndarray]) -> np.ndarray:
        return np.mean(outs, axis=0)


def _spec_key(spec: Any) -> tuple[Any, ...]:
    """What the members of one ensemble must share: EMG channels, angles, force components, rate."""
    return (tuple(spec.emg_names), tuple(spec.angle_names), tuple(spec.force_names), float(spec.fs_hz))


def load_members(paths: Sequence[str | os.PathLike[str]], what: str = "ensemble_factory") -> list[Any]:
    """The fitted models saved at ``paths`` (``force.io.load_model``), in order.

    Raises
    ------
    ValueError
        For no path, or (naming ``what``, the member and the first one) when a member's input
        spec (EMG channels, angles, force components, rate) differs from the first one's.
    """
    from myocollab.force.io import load_model

    if len(paths) < 1:
        raise ValueError(f"{what}: no model path given")
    models = [load_model(p) for p in paths]
    ref = _spec_key(models[0].spec_)
    for p, m in zip(paths[1:], models[1:], strict=True):
        if _spec_key(m.spec_) != ref:
            raise ValueError(f"{what}: {p} has inputs {_spec_key(m.spec_)}, {paths[0]} has {ref}; "
                             "an ensemble needs models of one calibration rig")
    return models


def ensemble_factory(paths: Sequence[str | os.PathLike[str]], fs_hz: float | None = None) -> Callable[[], Any]:
    """A factory of :class:`MeanForceSource` over the saved models at ``paths`` (each loaded once).

    Each member is the model's own ``streaming_source(fs_hz)``. One path gives the plain
    streaming factory (the paper's single model, the same numbers). The models must share the
    input spec (EMG channels, angles, rate, force components): a ``ValueError`` names the first
    one that differs (:func:`load_members`).
    """
    models = load_members(paths)
    for m in models:
        m.streaming_source(fs_hz)  # refuse a rate mismatch now, not at the first call
    if len(models) == 1:
        return lambda: models[0].streaming_source(fs_hz)
    return lambda: MeanForceSource([m.streaming_source(fs_hz) for m in models])

"""A seed ensemble of calibrated force models in the loop: a documented estimated-path deviation (issue 12).

Not in the paper (one AGA-TGNN per participant). On the estimated path the force model's error
near the hole is mostly a slow, model-specific wander of 1-2 N (``docs/results/force_estimated_path.md``);
K models trained on the same calibration session with different seeds disagree in it, so their
per-cycle mean has a smaller one. Cost: K trainings at calibration (the issue's target is <= 60 s
for ONE AGA-TGNN) and K streaming steps per control cycle.

:class:`MeanForceSource` is a :class:`myocollab.interfaces.ForceSource` whose estimate is the mean
of its members' (each keeps its own filter and recurrent state, fed the same chunks);
:func:`ensemble_factory` builds one per environment from saved model folders;
:func:`fit_seed_members` trains the further members of a calibration (``assembly compare
--calibration-seeds K``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from myocollab.force.residual import SumForceSource

__all__ = ["MeanForceSource", "ensemble_factory", "fit_seed_members"]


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


def ensemble_factory(paths: Sequence[str | os.PathLike[str]], fs_hz: float | None = None) -> Callable[[], Any]:
    """A factory of :class:`MeanForceSource` over the saved models at ``paths`` (each loaded once).

    One path gives the plain streaming factory (the paper's single model, the same numbers).
    The models must share the input spec (EMG channels, angles, rate, force components): a
    ``ValueError`` names the first one that differs.
    """
    from myocollab.force.io import load_model

    if len(paths) < 1:
        raise ValueError("ensemble_factory: no model path given")
    models = [load_model(p) for p in paths]
    ref = models[0].spec_

    def key(spec: Any) -> tuple[Any, ...]:
        return (tuple(spec.emg_names), tuple(spec.angle_names), tuple(spec.force_names), float(spec.fs_hz))

    for p, m in zip(paths[1:], models[1:], strict=True):
        if key(m.spec_) != key(ref):
            raise ValueError(f"ensemble_factory: {p} has inputs {key(m.spec_)}, {paths[0]} has {key(ref)}; "
                             "an ensemble needs models of one calibration rig")
    for m in models:
        m.streaming_source(fs_hz)  # refuse a rate mismatch now, not at the first call
    if len(models) == 1:
        return lambda: models[0].streaming_source(fs_hz)
    return lambda: MeanForceSource([m.streaming_source(fs_hz) for m in models])


def fit_seed_members(
    base_model: str | os.PathLike[str],
    calibration: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    seeds: Sequence[int],
    out_dir: str | os.PathLike[str],
) -> tuple[list[Any], list[float]]:
    """Train the model of ``base_model`` again on ``calibration`` with each of ``seeds``.

    ``calibration``: the recording file the base model was trained on, or the list of them in
    the same order (a calibration with rehearsal trials: ``Calibration.data_files``).

    The same model type, hyperparameters, feature settings and rig as the saved ``base_model``;
    only the seed differs. Member ``s`` is saved to ``out_dir/model_seed{s}``.

    Returns
    -------
    (paths, train_seconds)
        The saved folders and the wall time of each training, s.
    """
    import time
    from pathlib import Path

    from myocollab.data.io import read_recording
    from myocollab.force import make_estimator
    from myocollab.force.base import ForceEstimator

    base = ForceEstimator.load(base_model)
    files = [calibration] if isinstance(calibration, (str, os.PathLike)) else list(calibration)
    recs = [read_recording(Path(f)) for f in files]
    params = base.get_params()
    paths, secs = [], []
    for s in seeds:
        est = make_estimator(base.name, **{**params, "seed": int(s)}, feature_config=base.spec_.feature_config)
        t0 = time.perf_counter()
        est.fit(recs)
        secs.append(time.perf_counter() - t0)
        paths.append(est.save(Path(out_dir) / f"model_seed{int(s)}", rig=base.rig_))
    return paths, secs

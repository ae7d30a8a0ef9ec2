"""The seed ensemble's calibration training (issue 12 deviation), and a re-export of the ensemble.

:class:`MeanForceSource` and :func:`ensemble_factory` live in the force layer,
:mod:`myocollab.force.ensemble` (the runtime uses them too); they are re-exported here so the
offline callers (``assembly compare``, ``benchmarks/issue12``) keep their imports.
:func:`fit_seed_members` trains the further members of a calibration (``assembly compare
--calibration-seeds K``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from myocollab.force.ensemble import MeanForceSource, ensemble_factory

__all__ = ["MeanForceSource", "ensemble_factory", "fit_seed_members"]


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

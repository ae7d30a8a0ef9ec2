"""Force estimation from EMG and joint angles: AGA-TGNN (Eq. 5-10), ablations and baselines.

Estimators (``make_estimator(name)``): ``aga-tgnn``, ``fixed-tgnn``, ``lstm-only``, ``fos``,
``lstm``, ``deep-lstm``. Each has ``fit(recordings)``, ``predict(rec)``, ``save(dir)``,
``load(dir)`` and a streaming step used by :class:`~myocollab.force.streaming.StreamingForceEstimator`.
The seed ensemble (issue 12 deviation; offline and online): :mod:`myocollab.force.ensemble`.
"""

from myocollab.force.base import ForceEstimator, ForcePrediction
from myocollab.force.ensemble import MeanForceSource, ensemble_factory
from myocollab.force.io import ModelFileError, load_model, save_model
from myocollab.force.metrics import axis_metrics
from myocollab.force.registry import MODEL_NAMES, make_estimator

__all__ = [
    "MODEL_NAMES",
    "ForceEstimator",
    "ForcePrediction",
    "MeanForceSource",
    "ModelFileError",
    "axis_metrics",
    "ensemble_factory",
    "load_model",
    "make_estimator",
    "save_model",
]

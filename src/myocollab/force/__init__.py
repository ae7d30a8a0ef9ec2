"""Force estimation from EMG and joint angles: AGA-TGNN (Eq. 5-10), ablations and baselines.

Estimators (``make_estimator(name)``): ``aga-tgnn``, ``fixed-tgnn``, ``lstm-only``, ``fos``,
``lstm``, ``deep-lstm``. Each has ``fit(recordings)``, ``predict(rec)``, ``save(dir)``,
``load(dir)`` and a streaming step used by :class:`~myocollab.force.streaming.StreamingForceEstimator`.
"""

from myocollab.force.base import ForceEstimator, ForcePrediction
from myocollab.force.io import ModelFileError, load_model, save_model
from myocollab.force.metrics import axis_metrics
from myocollab.force.registry import MODEL_NAMES, make_estimator

__all__ = [
    "MODEL_NAMES",
    "ForceEstimator",
    "ForcePrediction",
    "ModelFileError",
    "axis_metrics",
    "load_model",
    "make_estimator",
    "save_model",
]

"""Names of the force models and :func:`make_estimator`."""

from __future__ import annotations

from typing import Any

from myocollab.force.base import ForceEstimator
from myocollab.force.fos import FOSEstimator, RidgeEstimator
from myocollab.force.neural import (
    AGATGNNEstimator,
    AGATGNNLiteralEstimator,
    DeepLSTMEstimator,
    FixedTGNNEstimator,
    LSTMEstimator,
    LSTMOnlyEstimator,
)
from myocollab.force.residual import ResidualAGATGNNEstimator

#: Registry name -> estimator class, in the order of the paper's tables.
ESTIMATORS: dict[str, type[ForceEstimator]] = {
    cls.name: cls
    for cls in (
        AGATGNNEstimator,
        AGATGNNLiteralEstimator,
        FixedTGNNEstimator,
        LSTMOnlyEstimator,
        FOSEstimator,
        LSTMEstimator,
        DeepLSTMEstimator,
        RidgeEstimator,
        ResidualAGATGNNEstimator,  # not in the paper: AGA-TGNN on the ridge residual (issue 12)
    )
}

#: Documented deviations that are built only when named: not in the default comparison (``force
#: compare`` without ``--models``), the demo or the benchmarks.
OPTIONAL_MODELS: tuple[str, ...] = ("aga-tgnn-residual",)
#: The models of the default comparison: the paper's six and the ridge reference, in table order.
MODEL_NAMES: tuple[str, ...] = tuple(n for n in ESTIMATORS if n not in OPTIONAL_MODELS)
#: Every model name (:data:`MODEL_NAMES` and :data:`OPTIONAL_MODELS`).
ALL_MODEL_NAMES: tuple[str, ...] = tuple(ESTIMATORS)


def make_estimator(name: str, **hyperparameters: Any) -> ForceEstimator:
    """Build the estimator ``name`` with ``hyperparameters`` (unknown keys raise ``TypeError``).

    Parameters
    ----------
    name : str
        One of :data:`ALL_MODEL_NAMES`: ``aga-tgnn, aga-tgnn-literal, fixed-tgnn, lstm-only, fos, lstm,
        deep-lstm`` (and ``ridge``, ``aga-tgnn-residual``).
    """
    key = name.strip().lower()
    if key not in ESTIMATORS:
        raise ValueError(f"unknown force model {name!r}; choose one of {', '.join(ALL_MODEL_NAMES)}")
    cls = ESTIMATORS[key]
    try:
        return cls(**hyperparameters)
    except TypeError as exc:
        raise TypeError(f"{key}: {exc}") from exc

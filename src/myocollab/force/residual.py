"""AGA-TGNN on the residual of a ridge fit: a documented architecture deviation (issue 12).

Not in the paper. On the held-out session the trained AGA-TGNN trails the ridge regression on
FOS's candidate set (EMG and angles at lags, all pairwise products: EMG x posture and posture x
posture terms) on x and z, most at the edge of posture coverage, where ridge's explicit
polynomial posture terms extrapolate and the network's saturating LSTM does not
(``docs/results/force_compare_task.md``). This model is boosting over that linear model:

    F_hat = ridge(e, theta) + net(e, theta)

* the ridge part is :class:`~myocollab.force.fos.RidgeEstimator` fitted as that model is (its
  penalty chosen per axis on the same chronological validation tail);
* the network part is the default AGA-TGNN (:class:`~myocollab.force.neural.AGATGNNEstimator`,
  theta in the adjacency and the LSTM) trained on the ridge residual ``F - ridge`` of the same
  training windows, with the same epoch budget, early stopping on the same validation tail (the
  residual's MSE) and everything else of the recipe; the residual is standardised per axis on the
  training part (its own normaliser, stored), so the loss weighs it as a force is weighed.

Both parts share the input spec and the feature / angle normalisers. The streaming step is the sum
of the two parts' steps (:meth:`ResidualAGATGNNEstimator.step_normalised`, so the generic
:class:`~myocollab.force.streaming.StreamingForceEstimator` serves it), and
:meth:`~ResidualAGATGNNEstimator.streaming_source` gives the faster online form: the sum of the ridge
part's and the network part's own streaming estimators (the network's compiled whole-chunk path).
Saved as one model directory: ``weights.pt`` holds both parts' tensors (``ridge.*``, ``net.*``),
``config.json`` the hyperparameters of both and the residual normaliser.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.force.base import ForceEstimator, PreparedData
from myocollab.force.fos import RidgeEstimator
from myocollab.force.neural import AGATGNNEstimator
from myocollab.force.pipeline import AffineScaler

__all__ = ["ResidualAGATGNNEstimator", "SumForceSource"]

#: The network part's hyperparameters (those of AGATGNNEstimator, feature_config aside).
_NET_PARAMS: tuple[str, ...] = tuple(
    k for k in inspect.signature(AGATGNNEstimator.__init__).parameters if k not in ("self", "feature_config")
)
_RIDGE_DEFAULTS: dict[str, Any] = {
    k: inspect.signature(RidgeEstimator.__init__).parameters[k].default for k in ("lags", "products", "alphas")
}


class ResidualAGATGNNEstimator(ForceEstimator):
    """Ridge on FOS's candidate set + AGA-TGNN on its residual; the estimate is their sum.

    Parameters
    ----------
    ridge_lags, ridge_products, ridge_alphas
        The ridge part (``lags``, ``products``, ``alphas`` of
        :class:`~myocollab.force.fos.RidgeEstimator`; the defaults are ridge's).
    feature_config : FeatureConfig, optional
    **net_hyperparameters
        Those of :class:`~myocollab.force.neural.AGATGNNEstimator` (``seed``, ``epochs``,
        ``patience_epochs``, ``val_fraction``, ``hidden_size``, ...; the same defaults). Unknown
        keys raise ``TypeError``. ``val_fraction`` is the validation tail of both parts.

    Attributes
    ----------
    ridge_ : RidgeEstimator
        The fitted linear part (force normaliser = this model's).
    net_part_ : AGATGNNEstimator
        The fitted network part; its force normaliser maps its output to the residual in N.
    residual_scaler_ : AffineScaler
        Per-axis standardisation of the residual, in units of this model's normalised force.
    """

    name: ClassVar[str] = "aga-tgnn-residual"
    uses_angles: ClassVar[bool] = True

    ridge_: RidgeEstimator
    net_part_: AGATGNNEstimator
    residual_scaler_: AffineScaler
    #: ``residual_scaler_.affine()``, (mean, scale) each (K,): set with it by
    #: :meth:`_set_residual_scaler`, read by every step.
    _residual_affine: tuple[np.ndarray, np.ndarray]

    def __init__(
        self,
        *,
        ridge_lags: tuple[int, ...] = _RIDGE_DEFAULTS["lags"],
        ridge_products: bool = _RIDGE_DEFAULTS["products"],
        ridge_alphas: tuple[float, ...] = _RIDGE_DEFAULTS["alphas"],
        feature_config: FeatureConfig | None = None,
        **net_hyperparameters: Any,
    ):
        unknown = sorted(set(net_hyperparameters) - set(_NET_PARAMS))
        if unknown:
            raise TypeError(f"unexpected hyperparameters {unknown}")
        probe = AGATGNNEstimator(feature_config=feature_config, **net_hyperparameters)  # validates them
        super().__init__(val_fraction=probe.val_fraction, seed=probe.seed, feature_config=feature_config)
        for k in _NET_PARAMS:
            setattr(self, k, getattr(probe, k))
        self.ridge_lags = tuple(int(v) for v in ridge_lags)
        self.ridge_products = bool(ridge_products)
        self.ridge_alphas = tuple(float(a) for a in ridge_alphas)
        self._make_ridge(feature_config)  # validates the ridge settings now

    # ------------------------------------------------------------------ parameters
    def get_params(self) -> dict[str, Any]:
        """The ridge part's settings and every hyperparameter of the network part."""
        out = {k: getattr(self, k) for k in ("ridge_lags", "ridge_products", "ridge_alphas")}
        out.update({k: getattr(self, k) for k in _NET_PARAMS})
        return out

    def _make_ridge(self, fcfg: FeatureConfig | None) -> RidgeEstimator:
        return RidgeEstimator(lags=self.ridge_lags, products=self.ridge_products, alphas=self.ridge_alphas,
                              val_fraction=self.val_fraction, feature_config=fcfg)

    def _make_net(self, fcfg: FeatureConfig | None) -> AGATGNNEstimator:
        return AGATGNNEstimator(feature_config=fcfg, **{k: getattr(self, k) for k in _NET_PARAMS})

    def _adopt(self, part: ForceEstimator, force: AffineScaler) -> None:
        """Give ``part`` this model's input spec and feature / angle normalisers, and ``force``."""
        part.spec_ = self.spec_
        part.scalers_ = {"features": self.scalers_["features"], "angles": self.scalers_["angles"], "force": force}
        part.session_reference_ = None
        part.fit_info_ = {k: v for k, v in getattr(self, "fit_info_", {}).items()
                          if k in ("n_recordings", "train_steps", "val_steps")}

    def _set_residual_scaler(self, rs: AffineScaler) -> None:
        """The one place ``residual_scaler_`` is set (fit, load), with its ``(mean, scale)``
        kept beside it for :meth:`step_normalised` (no array copies per step)."""
        self.residual_scaler_ = rs
        self._residual_affine = rs.affine()

    def _net_force_scaler(self) -> AffineScaler:
        """Network output -> residual in N: ``z * (s_r s_f) + m_r s_f`` (no force mean: ridge has it)."""
        _, s_f = self.scalers_["force"].affine()
        m_r, s_r = self.residual_scaler_.affine()
        d = self.residual_scaler_.to_dict()
        d["normaliser"] = {**d["normaliser"], "mean": [float(v) for v in m_r * s_f],
                           "scale": [float(v) for v in s_r * s_f]}
        return AffineScaler.from_dict(d)

    # ------------------------------------------------------------------ fitting
    def _fit_prepared(
        self,
        data: PreparedData,
        *,
        checkpoint_dir: str | os.PathLike[str] | None,
        resume: bool,
        progress: bool,
    ) -> None:
        fcfg = self.spec_.feature_config
        ridge = self._make_ridge(fcfg)
        self._adopt(ridge, self.scalers_["force"])
        ridge._fit_prepared(data, checkpoint_dir=None, resume=False, progress=False)

        def residual(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, ...]]:
            return [(e, a, f - ridge._predict_normalised(e, a)) for e, a, f in parts]

        r_train, r_val = residual(data.train), residual(data.val)
        self._set_residual_scaler(AffineScaler.fit(np.concatenate([r for _, _, r in r_train])))
        tr = self.residual_scaler_.transform
        net_data = PreparedData(train=[(e, a, tr(r)) for e, a, r in r_train], val=[(e, a, tr(r)) for e, a, r in r_val])
        net = self._make_net(fcfg)
        self._adopt(net, self._net_force_scaler())
        net._fit_prepared(net_data, checkpoint_dir=checkpoint_dir, resume=resume, progress=progress)
        self.ridge_, self.net_part_ = ridge, net
        self.train_result_ = net.train_result_
        info = net.fit_info_
        val_total = None
        if data.val:  # the sum's validation MSE in this model's normalised force units (a diagnostic)
            err = sum(float(np.sum((self._predict_normalised(e, a) - f) ** 2)) for e, a, f in data.val)
            val_total = err / sum(f.size for _, _, f in data.val)
        summary: dict[str, Any] = {k: info[k] for k in ("best_epoch", "epochs_run", "stopped_early", "history") if k in info}
        self.fit_info_.update(
            {
                **summary,
                "train_seconds": float(ridge.fit_info_.get("train_seconds", 0.0)) + float(info.get("train_seconds", 0.0)),
                "ridge_alpha": ridge.fit_info_.get("alpha"),
                "ridge_val_mse_by_alpha": ridge.fit_info_.get("val_mse_by_alpha"),
                "residual_std": [float(v) for v in self.residual_scaler_.affine()[1]],
                "val_mse_sum": val_total,
            }
        )

    # ------------------------------------------------------------------ inference
    def _predict_normalised(self, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        z_net = self.net_part_._predict_normalised(e, a)
        return self.ridge_._predict_normalised(e, a) + self.residual_scaler_.inverse(z_net)

    @property
    def history_len(self) -> int:
        return max(self.ridge_.history_len, self.net_part_.history_len)

    def init_state(self) -> Any:
        return (None, self.net_part_.init_state())  # ridge is stateless

    def step_normalised(self, e_hist: np.ndarray, a_hist: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """One model step: ridge's on its last ``ridge_.history_len`` rows plus the network's
        (de-standardised residual) on its last ``net_part_.history_len`` rows."""
        lr, ln = self.ridge_.history_len, self.net_part_.history_len
        y_r, s_r = self.ridge_.step_normalised(e_hist[-lr:], a_hist[-lr:], state[0])
        z_n, s_n = self.net_part_.step_normalised(e_hist[-ln:], a_hist[-ln:], state[1])
        m, s = self._residual_affine
        return np.asarray(y_r) + np.asarray(z_n) * s + m, (s_r, s_n)

    def adjacency(self, angles_deg: np.ndarray) -> np.ndarray | None:
        """The network part's A(theta) (Eq. 6-7) at ``angles_deg`` (P, A) degrees -> (P, C, C)."""
        self._require_fitted()
        return self.net_part_.adjacency(angles_deg)

    def streaming_source(self, fs_hz: float | None = None) -> SumForceSource:
        """A fresh online estimator: the sum of the two parts' streaming estimators (a ForceSource).

        The same numbers as ``StreamingForceEstimator(self)`` (and as :meth:`predict`); the network
        part runs its compiled whole-chunk path. ``fs_hz`` is checked against the model's rate.
        """
        from myocollab.force.streaming import StreamingForceEstimator

        self._require_fitted()
        return SumForceSource([StreamingForceEstimator(self.ridge_, fs_hz), StreamingForceEstimator(self.net_part_, fs_hz)])

    # ------------------------------------------------------------------ persistence hooks
    def _state_for_save(self) -> dict[str, Any]:
        state = {f"ridge.{k}": v for k, v in self.ridge_._state_for_save().items()}
        state.update({f"net.{k}": v for k, v in self.net_part_._state_for_save().items()})
        return state

    def _extra_config(self) -> dict[str, Any]:
        return {"ridge": self.ridge_._extra_config(), "net": self.net_part_._extra_config(),
                "residual_scaler": self.residual_scaler_.to_dict()}

    def _restore(self, state: dict[str, Any], extra: dict[str, Any]) -> None:
        for key in ("ridge", "residual_scaler"):
            if key not in extra:
                raise ValueError(f"config.json 'learned' lacks {key!r} (not an {self.name} model?)")
        other = sorted(k for k in state if not k.startswith(("ridge.", "net.")))
        if other:
            raise ValueError(f"weights {other[:4]} belong to neither part (ridge.*, net.*)")
        rs = AffineScaler.from_dict(extra["residual_scaler"])
        if rs.width != self.spec_.n_forces:
            raise ValueError(f"residual normaliser has {rs.width} columns, the spec {self.spec_.n_forces} force axes")
        self._set_residual_scaler(rs)
        fcfg = self.spec_.feature_config
        ridge = self._make_ridge(fcfg)
        self._adopt(ridge, self.scalers_["force"])
        ridge._restore({k[len("ridge."):]: v for k, v in state.items() if k.startswith("ridge.")}, dict(extra["ridge"]))
        net = self._make_net(fcfg)
        self._adopt(net, self._net_force_scaler())
        net._restore({k[len("net."):]: v for k, v in state.items() if k.startswith("net.")}, dict(extra.get("net", {})))
        self.ridge_, self.net_part_ = ridge, net
        self.train_result_ = None


class SumForceSource:
    """The per-cycle sum of several force sources' estimates (a ForceSource).

    Each member keeps its own filter and recurrent state and is fed the same chunks. The one
    place that combines force sources: the seed ensemble's
    :class:`~myocollab.force.ensemble.MeanForceSource` is this class with the mean
    (:meth:`_reduce`).

    Parameters
    ----------
    sources : sequence of ForceSource
        At least one; each returns the same number K of force components, N.
    """

    def __init__(self, sources: Sequence[Any]) -> None:
        if len(sources) < 1:
            raise ValueError(f"{type(self).__name__} needs at least one force source")
        self.sources = list(sources)

    def _reduce(self, outs: list[np.ndarray]) -> np.ndarray:
        """The members' estimates (all of one shape) combined: their sum."""
        return np.sum(outs, axis=0)

    def _combine(self, outs: list[np.ndarray]) -> np.ndarray:
        if len({o.shape for o in outs}) != 1:
            raise ValueError(f"{type(self).__name__}: the members return different shapes {[o.shape for o in outs]}")
        return self._reduce(outs)

    @property
    def n_forces(self) -> int:
        return int(self.sources[0].n_forces)

    def reset(self) -> None:
        """Reset every member (start of a trial)."""
        for s in self.sources:
            s.reset()

    def warm_up(self) -> None:
        """Warm up every member that can (compiled kernels now, not in the first cycle)."""
        for s in self.sources:
            if hasattr(s, "warm_up"):
                s.warm_up()

    def update_all(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """Every model-step estimate the chunk completed, (j, K) N: the members' combination."""
        return self._combine([np.asarray(s.update_all(emg, angles), dtype=np.float64) for s in self.sources])

    def update(self, emg: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """Feed ``emg`` (m, C) mV and ``angles`` (m, A) deg to every member; the combined estimate (K,) N."""
        return self._combine([np.asarray(s.update(emg, angles), dtype=np.float64).reshape(-1) for s in self.sources])

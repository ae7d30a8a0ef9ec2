"""Comparison controllers of section 4.5: ADC (Eq. 28), GPRIL, and SAC (stable-baselines3).

Each is a :class:`myocollab.interfaces.Controller` (``reset()``, ``act(F, dF) -> v``), and
each takes its constants from the demonstrations (leader force, follower speed) or from the
operator force range seen there — never from the test trials. The no-fuzzy ablation is the
proposed learner with ``ACConfig(fuzzy_replay=False)`` (see :mod:`myocollab.control.train`).

Every command goes through :func:`myocollab.safety.sanitize_velocity`.
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Any

import numpy as np

from myocollab.config import CONTROL_CYCLE_S, V_MAX_M_S
from myocollab.control.demo_data import DemoSamples
from myocollab.control.fuzzy import FuzzySubMotionClassifier, SubMotion
from myocollab.jit import kernel
from myocollab.safety import sanitize_velocity

_F64 = np.dtype(np.float64)

log = logging.getLogger(__name__)


class AdaptiveAdmittanceController:
    """Adaptive admittance control, ADC (Eq. 28), per axis.

    How it maps force to speed (admittance form, per axis d, with |F| the force magnitude)::

        k_p = clip((k_p_max - k_p_min) * (|F_d| - F_min) / (F_max - F_min) + k_p_min, k_p_min, k_p_max)
        k_d = 0.2 * sqrt(k_p)
        v_d = k_p * F_d + k_d * dF_d / dt          [mm/s, N, s], then /1000 and clamped to +-v_max

    Units: the paper gives ``k_d = 0.2 sqrt(k_p)`` without units; we read gains in mm/s per N
    (k_p) and mm/s per N/s (k_d), which gives a derivative term of the same order as the
    proportional one (in SI units the same formula makes k_d ~30x larger relative to k_p).
    The gain is scheduled on |F| (not signed F) so that pulling and pushing are treated alike.

    Parameters
    ----------
    kp_min_mm_s_n, kp_max_mm_s_n : float
        Gain range, mm/s per N (0 < min <= max).
    f_min_n, f_max_n : float
        Operator force range, N (0 <= min < max).
    cycle_s : float
        Control cycle dt, s (dF is per cycle).
    v_max_m_s : float
        Per-axis clamp, m/s.
    """

    name = "ADC"

    def __init__(
        self,
        kp_min_mm_s_n: float,
        kp_max_mm_s_n: float,
        f_min_n: float,
        f_max_n: float,
        cycle_s: float = CONTROL_CYCLE_S,
        v_max_m_s: float = V_MAX_M_S,
    ) -> None:
        if not 0 < kp_min_mm_s_n <= kp_max_mm_s_n:
            raise ValueError(f"ADC needs 0 < kp_min <= kp_max, got {kp_min_mm_s_n}, {kp_max_mm_s_n}")
        if not 0 <= f_min_n < f_max_n:
            raise ValueError(f"ADC needs 0 <= f_min < f_max, got {f_min_n}, {f_max_n}")
        if cycle_s <= 0:
            raise ValueError(f"cycle_s must be > 0, got {cycle_s}")
        self.kp_min_mm_s_n = float(kp_min_mm_s_n)
        self.kp_max_mm_s_n = float(kp_max_mm_s_n)
        self.f_min_n = float(f_min_n)
        self.f_max_n = float(f_max_n)
        self.cycle_s = float(cycle_s)
        self.v_max_m_s = float(v_max_m_s)
        if not v_max_m_s > 0:
            raise ValueError(f"v_max_m_s must be > 0, got {v_max_m_s}")
        self._speed: Any = _adc_kernel  # compiles on first use; warm_up() binds the compiled one

    @classmethod
    def from_demonstrations(cls, samples: DemoSamples, v_max_m_s: float = V_MAX_M_S) -> AdaptiveAdmittanceController:
        """Set the constants from leader-follower demonstrations.

        ``F_min, F_max`` = 5th and 95th percentiles of |F| over all axes (the operator's force
        range). The gain range is the follower's speed-to-force ratio ``median|v| / median|F|``
        in the lowest and the highest quartile of |F| (samples with |F| >= F_min and the speed
        in the force's direction); the smaller of the two is ``k_p_min``.
        """
        f, _, v = samples.pooled()
        af = np.abs(f)
        f_min, f_max = float(np.quantile(af, 0.05)), float(np.quantile(af, 0.95))
        if not f_max > f_min:
            raise ValueError("demonstrations hold no force variation; cannot set the ADC force range")
        use = (af >= f_min) & (f * v > 0)
        if use.sum() < 8:
            raise ValueError("fewer than 8 demonstration samples with speed along the force; cannot set ADC gains")
        af_u, av_u = af[use], np.abs(v[use]) * 1000.0
        q25, q75 = np.quantile(af_u, [0.25, 0.75])
        low, high = af_u <= q25, af_u >= q75
        k_low = float(np.median(av_u[low]) / max(np.median(af_u[low]), 1e-9))
        k_high = float(np.median(av_u[high]) / max(np.median(af_u[high]), 1e-9))
        return cls(min(k_low, k_high), max(k_low, k_high), f_min, f_max, samples.cycle_s, v_max_m_s)

    def gains(self, force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(k_p, k_d)`` per axis for forces (3,) N; mm/s per N and mm/s per N/s."""
        frac = (np.abs(np.asarray(force_n, dtype=np.float64)) - self.f_min_n) / (self.f_max_n - self.f_min_n)
        kp = np.clip((self.kp_max_mm_s_n - self.kp_min_mm_s_n) * frac + self.kp_min_mm_s_n, self.kp_min_mm_s_n, self.kp_max_mm_s_n)
        return kp, 0.2 * np.sqrt(kp)

    def derivative_m_s(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Eq. 28's derivative part alone, ``k_d(F) dF / dt / 1000`` (3,) m/s, unclamped (:meth:`gains`)."""
        _, kd = self.gains(np.asarray(force_n, dtype=np.float64).reshape(3))
        return np.asarray(kd * np.asarray(dforce_n, dtype=np.float64).reshape(3) / self.cycle_s / 1000.0)

    def reset(self) -> None:
        """Stateless; nothing to reset."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Eq. 28 speed, shape (3,), m/s, clamped by ``sanitize_velocity``'s rule.

        One compiled call: the unclamped speed is :meth:`speed_m_s` (equal to the numpy form
        ``(k_p F + k_d dF / dt) / 1000`` with :meth:`gains` bit for bit), then the clamp
        (equal to ``sanitize_velocity`` of it, NaN/inf included; tested).
        """
        f, df = force_n, dforce_n
        if not (type(f) is np.ndarray and f.dtype == _F64 and f.shape == (3,) and f.flags.c_contiguous):
            f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(3)
        if not (type(df) is np.ndarray and df.dtype == _F64 and df.shape == (3,) and df.flags.c_contiguous):
            df = np.ascontiguousarray(dforce_n, dtype=np.float64).reshape(3)
        v = np.empty(3)
        self._speed(f, df, self.kp_min_mm_s_n, self.kp_max_mm_s_n, self.f_min_n, self.f_max_n, self.cycle_s, self.v_max_m_s, v)
        return v

    def speed_m_s(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Unclamped Eq. 28 speed for forces of any length (N,), m/s."""
        f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(-1)
        df = np.ascontiguousarray(dforce_n, dtype=np.float64).reshape(-1)
        if f.shape != df.shape:
            raise ValueError(f"force_n and dforce_n must have the same length, got {f.shape} and {df.shape}")
        v = np.empty(f.shape[0])
        self._speed(f, df, self.kp_min_mm_s_n, self.kp_max_mm_s_n, self.f_min_n, self.f_max_n, self.cycle_s, 0.0, v)
        return v

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the kernel now, not in the first cycle."""
        self._speed = _adc_kernel.compiled()
        self.act(np.zeros(3), np.zeros(3))

    def to_json(self) -> dict[str, float]:
        """Constants, for the results file."""
        return {
            "kp_min_mm_s_n": self.kp_min_mm_s_n,
            "kp_max_mm_s_n": self.kp_max_mm_s_n,
            "f_min_n": self.f_min_n,
            "f_max_n": self.f_max_n,
            "cycle_s": self.cycle_s,
        }


@kernel
def _adc_kernel(
    f: np.ndarray, df: np.ndarray, kp_min: float, kp_max: float, f_min: float, f_max: float, cycle_s: float,
    v_max: float, out: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested against AdaptiveAdmittanceController.gains)
    """Eq. 28 per element, the operations of :meth:`AdaptiveAdmittanceController.gains` and
    ``(kp * f + kd * df / dt) / 1000`` in the same order (np.clip's NaN propagation kept).

    With ``v_max > 0`` the result is then passed through ``sanitize_velocity``'s rule in the same
    call (zero when any element is NaN/inf, else each clipped to +-v_max with the same
    comparisons; tested equal): :meth:`AdaptiveAdmittanceController.act` in one call. With
    ``v_max <= 0`` the speed is left unclamped (:meth:`~AdaptiveAdmittanceController.speed_m_s`).
    """
    n = f.shape[0]
    for i in range(n):
        frac = (abs(f[i]) - f_min) / (f_max - f_min)
        kp = (kp_max - kp_min) * frac + kp_min
        if kp < kp_min:
            kp = kp_min
        if kp > kp_max:
            kp = kp_max
        kd = 0.2 * np.sqrt(kp)
        out[i] = (kp * f[i] + kd * df[i] / cycle_s) / 1000.0
    if not v_max > 0:
        return
    for i in range(n):
        if not np.isfinite(out[i]):
            for k in range(n):
                out[k] = 0.0
            return
    for i in range(n):
        x = out[i]
        out[i] = v_max if x > v_max else (-v_max if x < -v_max else x)


class GPRILController:
    """Gaussian-process imitation learning, GPRIL: multi-model GPR from leader force to follower speed.

    One scikit-learn ``GaussianProcessRegressor`` per sub-motion (the fuzzy classes of
    Table 1, so the models split the state space the same way as our replay), each mapping the
    per-axis state ``[F_d/force_max, dF_d/dforce_max]`` to the follower speed ``V_d``; the axes
    are pooled (one model set shared by x, y, z, like the proposed policy). At run time the
    state's sub-motion picks the model and the posterior mean is the command. Kernel:
    ``ConstantKernel * RBF(length scales per input) + WhiteKernel``, hyperparameters by
    maximum marginal likelihood on the demonstrations; at most ``max_samples_per_model``
    samples per model (uniform random subsample, for the O(n^3) fit).

    Parameters
    ----------
    max_samples_per_model : int
        Subsample size per sub-motion GP.
    min_samples_per_model : int
        A sub-motion with fewer demonstration samples falls back to the pooled GP.
    v_max_m_s : float
        Per-axis clamp, m/s.
    random_state : int
        Seed of the subsampling and of the GP optimiser restarts.
    """

    name = "GPRIL"

    def __init__(
        self,
        max_samples_per_model: int = 300,
        min_samples_per_model: int = 20,
        v_max_m_s: float = V_MAX_M_S,
        random_state: int = 0,
    ) -> None:
        self.max_samples_per_model = max_samples_per_model
        self.min_samples_per_model = min_samples_per_model
        self.v_max_m_s = v_max_m_s
        self.random_state = random_state

    def fit(self, samples: DemoSamples, classifier: FuzzySubMotionClassifier) -> GPRILController:
        """Fit the per-sub-motion GPs on demonstration samples; returns self."""
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        if self.max_samples_per_model < 2:
            raise ValueError(f"max_samples_per_model must be >= 2, got {self.max_samples_per_model}")
        rng = np.random.default_rng(self.random_state)
        f, df, v = samples.pooled()
        x = self._x(f, df, classifier)
        part = classifier.classify(f, df)

        def one_gp(mask: np.ndarray) -> Any:
            idx = np.flatnonzero(mask)
            if idx.size > self.max_samples_per_model:
                idx = rng.choice(idx, self.max_samples_per_model, replace=False)
            kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF([0.5, 0.5], (1e-2, 1e2)) + WhiteKernel(0.1, (1e-6, 1e1))
            gp = GaussianProcessRegressor(kernel, normalize_y=True, random_state=self.random_state)
            with warnings.catch_warnings():  # a bound hit on clean data is expected, not a failure
                warnings.simplefilter("ignore", ConvergenceWarning)
                return gp.fit(x[idx], v[idx])

        self.classifier_ = classifier
        self.pooled_model_ = one_gp(np.ones(f.shape[0], dtype=bool))
        self.models_: list[Any] = []
        self.n_samples_ = np.zeros(len(SubMotion), dtype=np.int64)
        for p in SubMotion:
            m = part == p
            self.n_samples_[p] = int(m.sum())
            self.models_.append(one_gp(m) if m.sum() >= self.min_samples_per_model else self.pooled_model_)
        self._precompute()
        return self

    def _precompute(self) -> None:
        """The posterior means as kernel-weight products (what ``predict`` evaluates per cycle).

        For the kernel ``c * RBF(l) + White`` with ``normalize_y``, scikit-learn's posterior mean
        at a new x (never equal to a training input, so the white term is 0) is
        ``std * sum_i c * exp(-0.5 * |x/l - X_i/l|^2) * alpha_i + mean``. The scaled training
        inputs ``X_i / l``, ``c``, ``alpha``, ``mean`` and ``std`` of each sub-motion model are
        packed here into arrays (shape (4, n_max, 2) etc.) for :func:`_gpril_kernel`.
        """
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Product, Sum, WhiteKernel

        n_max = max(int(m.X_train_.shape[0]) for m in self.models_)
        k = len(self.models_)
        self._gp_xs = np.zeros((k, n_max, 2))
        self._gp_alpha = np.zeros((k, n_max))
        self._gp_n = np.zeros(k, dtype=np.int64)
        self._gp_par = np.zeros((k, 5))  # 1/l is not used: x / l is divided as scikit-learn does
        for p, m in enumerate(self.models_):
            kern = m.kernel_
            ok = (
                isinstance(kern, Sum) and isinstance(kern.k1, Product) and isinstance(kern.k2, WhiteKernel)
                and isinstance(kern.k1.k1, ConstantKernel) and isinstance(kern.k1.k2, RBF)
            )
            if not ok:  # pragma: no cover - fit() always builds this kernel
                raise RuntimeError(f"GPRIL model {p}: unexpected kernel {kern}")
            ls = np.broadcast_to(np.asarray(kern.k1.k2.length_scale, dtype=np.float64), (2,))
            alpha = np.asarray(m.alpha_, dtype=np.float64).reshape(-1)
            n = alpha.shape[0]
            self._gp_xs[p, :n] = np.asarray(m.X_train_, dtype=np.float64) / ls
            self._gp_alpha[p, :n] = alpha
            self._gp_n[p] = n
            self._gp_par[p] = (
                ls[0], ls[1], float(kern.k1.k1.constant_value),
                float(np.asarray(m._y_train_mean).reshape(())), float(np.asarray(m._y_train_std).reshape(())),
            )
        self._gp_kernel: Any = _gpril_kernel
        self._part = np.empty(3, dtype=np.int64)

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the kernels now, not in the first cycle."""
        self._gp_kernel = _gpril_kernel.compiled()
        self.classifier_.warm_up()
        self.act(np.ones(3), np.zeros(3))

    @staticmethod
    def _x(f: np.ndarray, df: np.ndarray, c: FuzzySubMotionClassifier) -> np.ndarray:
        return np.stack([np.asarray(f) / c.force_max_n, np.asarray(df) / c.dforce_max_n], axis=1)

    def predict(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Posterior-mean speed per sample (n,), m/s, unclamped."""
        if not hasattr(self, "models_"):
            raise RuntimeError("GPRILController is not fitted; call fit() first")
        f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(-1)
        df = np.ascontiguousarray(dforce_n, dtype=np.float64).reshape(-1)
        part = self.classifier_.classify(f, df)
        out = np.empty(f.shape[0])
        c = self.classifier_
        self._gp_kernel(f, df, c.force_max_n, c.dforce_max_n, part, self._gp_xs, self._gp_alpha, self._gp_n, self._gp_par, out)
        return out

    def predict_sklearn(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """:meth:`predict` through scikit-learn's ``GaussianProcessRegressor.predict`` (the reference)."""
        f = np.asarray(force_n, dtype=np.float64).reshape(-1)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(-1)
        x = self._x(f, df, self.classifier_)
        part = self.classifier_.classify(f, df)
        out = np.zeros(f.shape[0])
        for p in np.unique(part):
            m = part == p
            out[m] = self.models_[int(p)].predict(x[m])
        return out

    def reset(self) -> None:
        """Stateless; nothing to reset."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """GP speed per axis, shape (3,), m/s, clamped by ``sanitize_velocity``."""
        if not hasattr(self, "models_"):
            raise RuntimeError("GPRILController is not fitted; call fit() first")
        f = np.ascontiguousarray(force_n, dtype=np.float64).reshape(3)
        df = np.ascontiguousarray(dforce_n, dtype=np.float64).reshape(3)
        if not (math.isfinite(f[0] + f[1] + f[2]) and math.isfinite(df[0] + df[1] + df[2])):
            return np.zeros(3)
        c = self.classifier_
        part = c.classify_into(f, df, self._part)
        out = np.empty(3)
        self._gp_kernel(f, df, c.force_max_n, c.dforce_max_n, part, self._gp_xs, self._gp_alpha, self._gp_n, self._gp_par, out)
        return sanitize_velocity(out, self.v_max_m_s).velocity_m_s


@kernel
def _gpril_kernel(
    f: np.ndarray,
    df: np.ndarray,
    force_max: float,
    dforce_max: float,
    part: np.ndarray,
    xs: np.ndarray,
    alpha: np.ndarray,
    n: np.ndarray,
    par: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested against GaussianProcessRegressor.predict)
    """GPRIL posterior mean per element with the packed models of :meth:`GPRILController._precompute`:
    ``u = [f / force_max, df / dforce_max] / l``; ``out = std * sum_i c exp(-0.5 |u - xs_i|^2) alpha_i + mean``
    (scikit-learn's operations; only the order of the sum over i differs from its BLAS product)."""
    for j in range(f.shape[0]):
        p = part[j]
        u0 = (f[j] / force_max) / par[p, 0]
        u1 = (df[j] / dforce_max) / par[p, 1]
        c = par[p, 2]
        s = 0.0
        for i in range(n[p]):
            d0 = u0 - xs[p, i, 0]
            d1 = u1 - xs[p, i, 1]
            s += (c * np.exp(-0.5 * (d0 * d0 + d1 * d1))) * alpha[p, i]
        out[j] = par[p, 4] * s + par[p, 3]


class SB3Controller:
    """A stable-baselines3 policy (e.g. SAC) as a Controller.

    The observation is the environment's ``[F, dF]`` (6,) divided by ``obs_scale`` (the same
    scaling the policy was trained with, see :func:`myocollab.control.train.train_sac`); the
    command is ``model.predict(obs, deterministic=True)``, clamped.

    Parameters
    ----------
    model : stable_baselines3 model
        Anything with ``predict(obs, deterministic=...)``.
    obs_scale : ndarray, shape (6,)
        Divisors of the raw observation.
    name : str
        Label in reports.
    """

    def __init__(self, model: Any, obs_scale: np.ndarray, name: str = "SAC", v_max_m_s: float = V_MAX_M_S) -> None:
        self.model = model
        self.obs_scale = np.asarray(obs_scale, dtype=np.float64).reshape(6)
        if not np.all(self.obs_scale > 0):
            raise ValueError(f"obs_scale must be positive, got {self.obs_scale}")
        self.name = name
        self.v_max_m_s = v_max_m_s

    def reset(self) -> None:
        """Stateless (the SB3 policies used here are feed-forward)."""

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        """Deterministic policy action, shape (3,), m/s, clamped."""
        obs = np.concatenate([np.asarray(force_n, dtype=np.float64).reshape(3), np.asarray(dforce_n, dtype=np.float64).reshape(3)])
        if not np.all(np.isfinite(obs)):
            return np.zeros(3)
        action, _ = self.model.predict((obs / self.obs_scale).astype(np.float32), deterministic=True)
        return sanitize_velocity(np.asarray(action, dtype=np.float64).reshape(3), self.v_max_m_s).velocity_m_s


def sac_obs_scale(force_max_n: float, dforce_max_n: float) -> np.ndarray:
    """The observation divisors used for SAC: the fuzzy preset maxima, shape (6,)."""
    if not (math.isfinite(force_max_n) and force_max_n > 0 and math.isfinite(dforce_max_n) and dforce_max_n > 0):
        raise ValueError(f"scales must be finite and > 0, got {force_max_n}, {dforce_max_n}")
    return np.array([force_max_n] * 3 + [dforce_max_n] * 3, dtype=np.float64)

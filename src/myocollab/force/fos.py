"""Fast orthogonal search (Korenberg 1989) for a sparse polynomial force model.

Candidates are the constant, every EMG feature and angle at each lag of ``FOSConfig.lags`` (the
*base terms*) and, with ``products=True``, all pairwise products and squares of the base terms,
EMG x angle cross terms included. Terms are added greedily by the largest reduction of the
mean-squared error. Everything runs on time averages: with the candidates' mean products
``G[m, r] = mean(p_m p_r)`` and ``c[m] = mean(p_m y)``, Korenberg's modified Cholesky recursion

    D(m, r) = G[m, s_r] - sum_{i<r} alpha(s_r, i) D(m, i),   alpha(m, r) = D(m, r) / D(s_r, r)
    C(m)    = c[m]      - sum_{i<r} alpha(m, i) C(s_i)
    Q(m)    = C(m)^2 / D(m, m)        (MSE reduction of adding candidate m)

is updated once per selected term for all candidates at the same time (no refit per candidate).
The coefficients of the orthogonal expansion, ``g_r = C(s_r) / D(s_r, r)``, map back to the
candidate coefficients by one triangular solve, ``a = L^-T g`` with ``L[r, i] = alpha(s_r, i)``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from myocollab.config import FeatureConfig
from myocollab.force.base import ForceEstimator, PreparedData
from myocollab.force.config import FOSConfig


@dataclass(frozen=True)
class FOSResult:
    """Outcome of :func:`fast_orthogonal_search` for one output.

    Attributes
    ----------
    selected : ndarray of int, shape (M,)
        Candidate indices in selection order (the first is the one forced first, e.g. a constant).
    coef : ndarray, shape (M,)
        Coefficients of the selected candidates (``y_hat = P[:, selected] @ coef``).
    mse_path : ndarray, shape (M,)
        Residual mean square after each selection.
    """

    selected: np.ndarray
    coef: np.ndarray
    mse_path: np.ndarray


def fast_orthogonal_search(
    gram: np.ndarray,
    cross: np.ndarray,
    y_mean_square: float,
    *,
    max_terms: int,
    min_reduction: float,
    min_rel_energy: float = 1e-9,
    first: int | None = 0,
) -> tuple[FOSResult, list[np.ndarray]]:
    """Greedy term selection with Korenberg's recursion on time averages.

    Parameters
    ----------
    gram : ndarray, shape (n, n)
        ``mean(p_m p_r)`` over samples for all candidate pairs.
    cross : ndarray, shape (n,)
        ``mean(p_m y)``.
    y_mean_square : float
        ``mean(y^2)``.
    max_terms : int
        Largest number of selected terms (including ``first``).
    min_reduction : float
        Stop when the best MSE reduction ``Q`` falls below this (absolute, in y units squared).
    min_rel_energy : float
        Skip candidates whose orthogonal residual energy is below this fraction of ``gram[m, m]``.
    first : int or None
        Candidate selected first regardless of ``Q`` (the constant); None for none.

    Returns
    -------
    result : FOSResult
    prefix_coefs : list of ndarray
        ``prefix_coefs[k]`` are the coefficients of the first ``k + 1`` selected terms alone
        (what the model would be if the search had stopped there); the last equals ``result.coef``.
    """
    gram = np.asarray(gram, dtype=np.float64)
    cross = np.asarray(cross, dtype=np.float64)
    n = gram.shape[0]
    diag = np.diag(gram).copy()
    d_self = diag.copy()
    c_orth = cross.copy()
    available = np.ones(n, dtype=bool)
    d_cols: list[np.ndarray] = []
    alpha_cols: list[np.ndarray] = []
    selected: list[int] = []
    g: list[float] = []
    mse = float(y_mean_square)
    mse_path: list[float] = []
    energy_floor = min_rel_energy * np.maximum(diag, 1e-300)
    for r in range(min(max_terms, n)):
        if r == 0 and first is not None:
            j = int(first)
        else:
            ok = available & (d_self > energy_floor)
            if not ok.any():
                break
            q = np.where(ok, c_orth**2 / np.where(ok, d_self, 1.0), -np.inf)
            j = int(np.argmax(q))
            if q[j] < min_reduction:
                break
        d_r = gram[:, j].copy()
        for a_i, d_i in zip(alpha_cols, d_cols, strict=True):
            d_r -= a_i[j] * d_i
        d_rr = d_r[j]
        if not d_rr > 0:
            break
        alpha_r = d_r / d_rr
        c_r = c_orth[j]
        g.append(c_r / d_rr)
        mse -= c_r * c_r / d_rr
        c_orth = c_orth - alpha_r * c_r
        d_self = d_self - alpha_r * d_r
        d_cols.append(d_r)
        alpha_cols.append(alpha_r)
        available[j] = False
        selected.append(j)
        mse_path.append(mse)
    m = len(selected)
    lower = np.eye(m)
    for r in range(m):
        for i in range(r):
            lower[r, i] = alpha_cols[i][selected[r]]
    gv = np.asarray(g)
    prefix = [_back_substitute(lower[: k + 1, : k + 1], gv[: k + 1]) for k in range(m)]
    coef = prefix[-1] if prefix else np.zeros(0)
    return FOSResult(np.asarray(selected, dtype=int), coef, np.asarray(mse_path)), prefix


def _back_substitute(lower: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Solve ``lower.T @ a = g`` for unit lower-triangular ``lower``."""
    from scipy.linalg import solve_triangular

    return np.asarray(solve_triangular(lower.T, g, lower=False, unit_diagonal=True))


# ---------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class QuadraticStep:
    """Per-axis polynomials in the base terms (:meth:`CandidateSet.quadratic_form`).

    Attributes
    ----------
    lags, signals : ndarray of int, shape (n_base,)
        Each base term's lag (model steps) and signal column (features, then angles).
    c0 : ndarray, shape (K,)
        Constants.
    w : ndarray, shape (K, n_base)
        Linear coefficients.
    quad : ndarray, shape (K, n_base * n_base)
        Product coefficients, ``quad[k, i * n_base + j]`` for ``b_i b_j`` (i <= j; the rest 0).
    """

    lags: np.ndarray
    signals: np.ndarray
    c0: np.ndarray
    w: np.ndarray
    quad: np.ndarray

    def step(self, z_hist: np.ndarray) -> np.ndarray:
        """The K outputs at the newest step of the history ``z_hist`` (H, S), oldest first."""
        b = z_hist[z_hist.shape[0] - 1 - self.lags, self.signals]
        return self.c0 + self.w @ b + self.quad @ np.outer(b, b).ravel()


@dataclass(frozen=True)
class CandidateSet:
    """Names and structure of the FOS candidates.

    Attributes
    ----------
    base : list of (signal index, lag)
        Base terms; signals are the features then the angles.
    terms : list of tuple of int
        Each candidate as a tuple of base-term indices: () constant, (b,) linear, (b1, b2) product.
    names : list of str
        Readable name of each candidate, e.g. ``"emg2[t-3]*elbow[t]"``.
    """

    base: list[tuple[int, int]]
    terms: list[tuple[int, ...]]
    names: list[str]

    @classmethod
    def build(cls, signal_names: list[str], cfg: FOSConfig) -> CandidateSet:
        base = [(s, int(lag)) for lag in cfg.lags for s in range(len(signal_names))]
        base_names = [f"{signal_names[s]}[t]" if lag == 0 else f"{signal_names[s]}[t-{lag}]" for s, lag in base]
        terms: list[tuple[int, ...]] = [()] + [(b,) for b in range(len(base))]
        if cfg.products:
            terms += [(b1, b2) for b1 in range(len(base)) for b2 in range(b1, len(base))]
        names = ["1" if not t else "*".join(base_names[b] for b in t) for t in terms]
        return cls(base, terms, names)

    def base_matrix(self, z: np.ndarray) -> np.ndarray:
        """Base terms (m, n_base) from signals ``z`` (m, S), lags edge-padded at the start."""
        m = z.shape[0]
        cols = []
        for s, lag in self.base:
            idx = np.clip(np.arange(m) - lag, 0, None)
            cols.append(z[idx, s])
        return np.stack(cols, axis=1) if cols else np.zeros((m, 0))

    def matrix(self, z: np.ndarray, which: list[int] | None = None) -> np.ndarray:
        """Candidate columns (m, n) (or only the candidates ``which``)."""
        b = self.base_matrix(z)
        idx = range(len(self.terms)) if which is None else which
        cols = []
        for k in idx:
            t = self.terms[k]
            col = np.ones(z.shape[0])
            for bi in t:
                col = col * b[:, bi]
            cols.append(col)
        return np.stack(cols, axis=1) if cols else np.zeros((z.shape[0], 0))

    def quadratic_form(self, selected: list[list[int]], coef: list[np.ndarray]) -> QuadraticStep:
        """The per-axis polynomials ``sum_i coef[k][i] * candidate[selected[k][i]]`` in the base terms.

        Every candidate is a constant, a base term or a product of two base terms, so axis k's
        polynomial is ``c0[k] + W[k] @ b + b @ Q[k] @ b`` for the base terms ``b`` (n_base,) at the
        newest step; the streaming step evaluates that form (a few microseconds) instead of each
        candidate in turn (:meth:`evaluate_step`, ~1.6 ms for ridge's 496 candidates). The same
        polynomial, so the same numbers to rounding.

        Parameters
        ----------
        selected : list (K) of list of int
            Per force axis, candidate indices.
        coef : list (K) of ndarray, shape (len(selected[k]),)
            Their coefficients.
        """
        nb, k_out = len(self.base), len(coef)
        c0, w, quad = np.zeros(k_out), np.zeros((k_out, nb)), np.zeros((k_out, nb * nb))
        for k, (sel, ck) in enumerate(zip(selected, coef, strict=True)):
            for i, c in zip(sel, ck, strict=True):
                t = self.terms[i]
                if len(t) == 0:
                    c0[k] += c
                elif len(t) == 1:
                    w[k, t[0]] += c
                elif len(t) == 2:
                    quad[k, t[0] * nb + t[1]] += c
                else:  # CandidateSet.build makes no such term
                    raise ValueError(f"candidate {self.names[i]!r} is of degree {len(t)}; the step form takes at most 2")
        lags = np.array([lag for _, lag in self.base], dtype=np.intp)
        sig = np.array([s for s, _ in self.base], dtype=np.intp)
        return QuadraticStep(lags, sig, c0, w, quad)

    def evaluate_step(self, z_hist: np.ndarray, which: list[int]) -> np.ndarray:
        """Selected candidates at the newest step from a history (H, S), oldest first -> (len(which),).

        Candidate by candidate: the reference for :meth:`quadratic_form` (tests)."""
        h = z_hist.shape[0]
        out = np.empty(len(which))
        for n, k in enumerate(which):
            v = 1.0
            for bi in self.terms[k]:
                s, lag = self.base[bi]
                v *= z_hist[h - 1 - lag, s]
            out[n] = v
        return out


class FOSEstimator(ForceEstimator):
    """FOS baseline: per force axis, a sparse polynomial in EMG features, angles and their lags.

    Parameters
    ----------
    lags, products, max_terms, min_rel_reduction, min_rel_energy
        See :class:`~myocollab.force.config.FOSConfig`.
    val_fraction : float
        Chronological tail held out; the number of terms is cut back to the prefix with the lowest
        validation MSE (the search itself only sees the training part).
    seed : int
        Unused (FOS is deterministic); kept for a uniform interface.
    feature_config : FeatureConfig, optional

    Attributes
    ----------
    candidates_ : CandidateSet
    selected_ : list of list of int
        Per axis, the chosen candidate indices.
    coef_ : list of ndarray
        Per axis, their coefficients (normalised units).
    """

    name = "fos"
    uses_angles = True

    def __init__(
        self,
        *,
        lags: tuple[int, ...] = (0, 3, 6),
        products: bool = True,
        max_terms: int = 40,
        min_rel_reduction: float = 1e-4,
        min_rel_energy: float = 1e-9,
        val_fraction: float = 0.15,
        seed: int = 0,
        feature_config: FeatureConfig | None = None,
    ):
        super().__init__(val_fraction=val_fraction, seed=seed, feature_config=feature_config)
        self.lags = lags
        self.products = products
        self.max_terms = max_terms
        self.min_rel_reduction = min_rel_reduction
        self.min_rel_energy = min_rel_energy

    def fos_config(self) -> FOSConfig:
        return FOSConfig(
            lags=tuple(int(v) for v in self.lags),
            products=self.products,
            max_terms=self.max_terms,
            min_rel_reduction=self.min_rel_reduction,
            min_rel_energy=self.min_rel_energy,
        )

    def _signal_names(self) -> list[str]:
        return list(self.spec_.emg_names) + list(self.spec_.angle_names)

    def _fit_prepared(
        self,
        data: PreparedData,
        *,
        checkpoint_dir: str | os.PathLike[str] | None,
        resume: bool,
        progress: bool,
    ) -> None:
        t0 = time.perf_counter()
        cfg = self.fos_config()
        cands = CandidateSet.build(self._signal_names(), cfg)
        k_out = self.spec_.n_forces
        n = len(cands.terms)
        gram = np.zeros((n, n))
        cross = np.zeros((n, k_out))
        ysq = np.zeros(k_out)
        ysum = np.zeros(k_out)
        count = 0
        for e, a, f in data.train:
            p = cands.matrix(np.concatenate([e, a], axis=1))
            gram += p.T @ p
            cross += p.T @ f
            ysq += np.sum(f * f, axis=0)
            ysum += np.sum(f, axis=0)
            count += f.shape[0]
        gram /= count
        cross /= count
        ysq /= count
        var = ysq - (ysum / count) ** 2
        val_p = [cands.matrix(np.concatenate([e, a], axis=1)) for e, a, _ in data.val]
        val_y = [f for _, _, f in data.val]
        selected: list[list[int]] = []
        coefs: list[np.ndarray] = []
        paths: list[list[float]] = []
        for k in range(k_out):
            res, prefix = fast_orthogonal_search(
                gram,
                cross[:, k],
                float(ysq[k]),
                max_terms=cfg.max_terms,
                min_reduction=cfg.min_rel_reduction * max(float(var[k]), 1e-12),
                min_rel_energy=cfg.min_rel_energy,
                first=0,
            )
            keep = len(res.selected)
            val_mse: list[float] = []
            if val_p:
                for j in range(len(res.selected)):
                    sel = res.selected[: j + 1]
                    err = sum(float(np.sum((p[:, sel] @ prefix[j] - y[:, k]) ** 2)) for p, y in zip(val_p, val_y, strict=True))
                    val_mse.append(err / sum(y.shape[0] for y in val_y))
                keep = int(np.argmin(val_mse)) + 1
            selected.append([int(v) for v in res.selected[:keep]])
            coefs.append(np.asarray(prefix[keep - 1]))
            paths.append(val_mse)
        self.candidates_ = cands
        self.selected_ = selected
        self.coef_ = coefs
        self.fit_info_.update(
            {
                "n_candidates": n,
                "terms": [[cands.names[i] for i in sel] for sel in selected],
                "val_mse_path": paths,
                "train_seconds": time.perf_counter() - t0,
            }
        )

    def _predict_normalised(self, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        z = np.concatenate([e, a], axis=1)
        out = np.empty((z.shape[0], len(self.selected_)))
        for k, (sel, coef) in enumerate(zip(self.selected_, self.coef_, strict=True)):
            out[:, k] = self.candidates_.matrix(z, sel) @ coef
        return out

    @property
    def history_len(self) -> int:
        return int(max(self.fos_config().lags)) + 1

    def init_state(self) -> None:
        return None

    def step_normalised(self, e_hist: np.ndarray, a_hist: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """One model step: the selected polynomial as ``c0 + W b + b^T Q b`` in the base terms
        (:meth:`CandidateSet.quadratic_form`, built once per fitted/loaded model); the same numbers
        to rounding as :meth:`step_by_candidate` and the batch prediction."""
        cache = self.__dict__.get("_step_form")
        if cache is None or cache[0] is not self.selected_ or cache[1] is not self.coef_:
            cache = self._step_form = (self.selected_, self.coef_, self.candidates_.quadratic_form(self.selected_, self.coef_))
        return cache[2].step(np.concatenate([e_hist, a_hist], axis=1)), state

    def step_by_candidate(self, e_hist: np.ndarray, a_hist: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """The step candidate by candidate (the reference :meth:`step_normalised` is tested against)."""
        z = np.concatenate([e_hist, a_hist], axis=1)
        y = np.array(
            [
                float(self.candidates_.evaluate_step(z, sel) @ coef)
                for sel, coef in zip(self.selected_, self.coef_, strict=True)
            ]
        )
        return y, state

    def terms(self) -> dict[str, list[tuple[str, float]]]:
        """Per force axis, the selected terms and their coefficients (normalised units)."""
        self._require_fitted()
        return {
            name: [(self.candidates_.names[i], float(c)) for i, c in zip(sel, coef, strict=True)]
            for name, sel, coef in zip(self.spec_.force_names, self.selected_, self.coef_, strict=True)
        }

    # ------------------------------------------------------------------ persistence hooks
    def _state_for_save(self) -> dict[str, Any]:
        return {f"coef_{k}": torch.as_tensor(c, dtype=torch.float64) for k, c in enumerate(self.coef_)}

    def _extra_config(self) -> dict[str, Any]:
        return {"selected": self.selected_, "terms": [[self.candidates_.names[i] for i in s] for s in self.selected_]}

    def _restore(self, state: dict[str, Any], extra: dict[str, Any]) -> None:
        cands = CandidateSet.build(self._signal_names(), self.fos_config())
        selected = [[int(v) for v in s] for s in extra["selected"]]
        if len(selected) != self.spec_.n_forces:
            raise ValueError(f"FOS model lists {len(selected)} axes but the spec has {self.spec_.n_forces}")
        coefs = []
        for k, sel in enumerate(selected):
            if any(not 0 <= i < len(cands.terms) for i in sel):
                raise ValueError("FOS model refers to candidate terms that do not exist for its configuration")
            key = f"coef_{k}"
            if key not in state or tuple(state[key].shape) != (len(sel),):
                raise ValueError(f"FOS weights lack {key} of shape ({len(sel)},)")
            coefs.append(state[key].numpy().astype(np.float64))
        self.candidates_ = cands
        self.selected_ = selected
        self.coef_ = coefs


class RidgeEstimator(FOSEstimator):
    """Ridge regression on FOS's whole candidate set: the same features with posture terms.

    The regressors are every candidate of :class:`CandidateSet` (constant, each normalised EMG
    feature and angle at the lags ``lags``, and with ``products=True`` all pairwise products and
    squares, EMG x angle and angle x angle terms included: 496 for 6 EMG + 4 angles at 3 lags).
    Per force axis, ``a = (G + alpha P)^-1 c`` with ``G``, ``c`` the training means of ``p p^T``
    and ``p y`` and ``P`` the identity without the constant; ``alpha`` is chosen from ``alphas``
    by the validation MSE (the chronological tail of the training recording), as every model's
    settings are.

    Parameters
    ----------
    lags, products
        See :class:`~myocollab.force.config.FOSConfig`.
    alphas : tuple of float
        Candidate ridge penalties (normalised units).
    val_fraction, seed, feature_config
        As for every estimator (``seed`` is unused: the fit is deterministic).
    """

    name = "ridge"
    uses_angles = True

    def __init__(
        self,
        *,
        lags: tuple[int, ...] = (0, 3, 6),
        products: bool = True,
        alphas: tuple[float, ...] = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0),
        val_fraction: float = 0.15,
        seed: int = 0,
        feature_config: FeatureConfig | None = None,
    ):
        super().__init__(lags=lags, products=products, val_fraction=val_fraction, seed=seed,
                         feature_config=feature_config)
        if not alphas or any(not (float(a) >= 0) for a in alphas):
            raise ValueError(f"ridge: alphas must be non-negative numbers, got {alphas!r}")
        self.alphas = tuple(float(a) for a in alphas)

    def _fit_prepared(
        self,
        data: PreparedData,
        *,
        checkpoint_dir: str | os.PathLike[str] | None,
        resume: bool,
        progress: bool,
    ) -> None:
        t0 = time.perf_counter()
        cands = CandidateSet.build(self._signal_names(), self.fos_config())
        n = len(cands.terms)
        k_out = self.spec_.n_forces
        gram = np.zeros((n, n))
        cross = np.zeros((n, k_out))
        count = 0
        for e, a, f in data.train:
            p = cands.matrix(np.concatenate([e, a], axis=1))
            gram += p.T @ p
            cross += p.T @ f
            count += f.shape[0]
        gram /= count
        cross /= count
        pen = np.eye(n)
        pen[0, 0] = 0.0  # the constant is not shrunk
        val_p = [cands.matrix(np.concatenate([e, a], axis=1)) for e, a, _ in data.val]
        val_y = [f for _, _, f in data.val]
        n_val = sum(y.shape[0] for y in val_y)
        best: list[tuple[float, float, np.ndarray]] = [(np.inf, 0.0, np.zeros(n))] * k_out
        scores: dict[str, list[float]] = {}
        for alpha in self.alphas:
            coef = np.linalg.lstsq(gram + alpha * pen, cross, rcond=None)[0]  # (n, K)
            if val_p:
                err = sum(np.sum((p @ coef - y) ** 2, axis=0) for p, y in zip(val_p, val_y, strict=True)) / n_val
            else:
                err = np.zeros(k_out)
            scores[f"{alpha:g}"] = [float(v) for v in err]
            for k in range(k_out):
                if float(err[k]) < best[k][0]:
                    best[k] = (float(err[k]), alpha, coef[:, k].copy())
        self.candidates_ = cands
        self.selected_ = [list(range(n)) for _ in range(k_out)]
        self.coef_ = [b[2] for b in best]
        self.fit_info_.update(
            {
                "n_candidates": n,
                "alpha": [b[1] for b in best],
                "val_mse_by_alpha": scores,
                "train_seconds": time.perf_counter() - t0,
            }
        )

    def _predict_normalised(self, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        p = self.candidates_.matrix(np.concatenate([e, a], axis=1))
        return np.stack([p @ c for c in self.coef_], axis=1)

    def _extra_config(self) -> dict[str, Any]:
        return {"selected": self.selected_}

"""Per-channel standardisation of features, fitted on training data only.

Habit 10 of STYLE.md: statistics fitted on the training split are frozen and saved with the
model (``to_dict``/``from_dict`` are JSON-safe); the online loop loads them and never refits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Normaliser"]

_FORMAT = "myocollab.Normaliser/1"


class Normaliser:
    """``(x - mean_) / scale_`` per channel, scikit-learn style.

    Parameters
    ----------
    eps : float
        A channel whose standard deviation is <= ``eps`` counts as constant: its ``scale_``
        is set to 1 (so transform only removes the mean and never divides by ~0), and its
        index is listed in ``constant_channels_``.

    Attributes
    ----------
    mean_ : ndarray, shape (C,)
        Per-channel mean of the training data (feature units, e.g. mV RMS).
    scale_ : ndarray, shape (C,)
        Per-channel population standard deviation (ddof = 0), or 1 for constant channels.
    n_channels_ : int
        C seen in :meth:`fit`.
    n_samples_seen_ : int
        Rows used in :meth:`fit`.
    constant_channels_ : tuple of int
        Channels whose standard deviation was <= ``eps``.
    """

    def __init__(self, eps: float = 1e-12) -> None:
        self.eps = eps

    # ------------------------------------------------------------------ fitting
    def fit(self, x: np.ndarray) -> Normaliser:
        """Learn mean and scale from TRAINING data only (never from validation/test data).

        Parameters
        ----------
        x : ndarray, shape (n, C)
            Training features, n >= 1, all finite.

        Returns
        -------
        Normaliser
            ``self``.
        """
        if not self.eps >= 0:
            raise ValueError(f"Normaliser.eps must be >= 0, got {self.eps}")
        arr = self._check_2d(x, "fit")
        if arr.shape[0] < 1:
            raise ValueError("Normaliser.fit needs at least one sample, got 0 rows")
        finite = np.isfinite(arr)
        if not finite.all():
            row, col = np.argwhere(~finite)[0]
            raise ValueError(f"Normaliser.fit: non-finite value at row {row}, channel {col}")
        mean = arr.mean(axis=0)
        std = arr.std(axis=0)
        constant = std <= self.eps
        self.mean_ = mean
        self.scale_ = np.where(constant, 1.0, std)
        self.n_channels_ = int(arr.shape[1])
        self.n_samples_seen_ = int(arr.shape[0])
        self.constant_channels_ = tuple(int(i) for i in np.flatnonzero(constant))
        return self

    @property
    def is_fitted(self) -> bool:
        """True once :meth:`fit` or :meth:`from_dict` has set the statistics."""
        return hasattr(self, "mean_")

    # ------------------------------------------------------------------ transforms
    def transform(self, x: np.ndarray) -> np.ndarray:
        """Standardise ``x`` (shape (n, C) or (C,)) with the fitted statistics."""
        arr = self._check_input(x, "transform")
        return (arr - self.mean_) / self.scale_

    def inverse_transform(self, z: np.ndarray) -> np.ndarray:
        """Undo :meth:`transform`: ``z * scale_ + mean_``."""
        arr = self._check_input(z, "inverse_transform")
        return arr * self.scale_ + self.mean_

    def fit_transform(self, x: np.ndarray) -> np.ndarray:
        """:meth:`fit` then :meth:`transform` on the same (training) data."""
        return self.fit(x).transform(x)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary of the fitted statistics (plain floats and lists)."""
        self._require_fitted("to_dict")
        return {
            "format": _FORMAT,
            "eps": float(self.eps),
            "n_channels": self.n_channels_,
            "n_samples_seen": self.n_samples_seen_,
            "mean": [float(v) for v in self.mean_],
            "scale": [float(v) for v in self.scale_],
            "constant_channels": list(self.constant_channels_),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Normaliser:
        """Rebuild a fitted normaliser from :meth:`to_dict` output (validated)."""
        if not isinstance(d, dict):
            raise ValueError(f"Normaliser.from_dict expects a dict, got {type(d).__name__}")
        if d.get("format") != _FORMAT:
            raise ValueError(f"Normaliser.from_dict: field 'format' must be {_FORMAT!r}, got {d.get('format')!r}")
        for key in ("mean", "scale", "n_channels"):
            if key not in d:
                raise ValueError(f"Normaliser.from_dict: missing field {key!r}")
        mean = np.asarray(d["mean"], dtype=np.float64)
        scale = np.asarray(d["scale"], dtype=np.float64)
        c = int(d["n_channels"])
        if mean.shape != (c,) or scale.shape != (c,):
            raise ValueError(
                f"Normaliser.from_dict: fields 'mean' and 'scale' must have {c} values, got "
                f"{mean.shape[0] if mean.ndim else 0} and {scale.shape[0] if scale.ndim else 0}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise ValueError("Normaliser.from_dict: 'mean' must be finite and 'scale' finite and > 0")
        obj = cls(eps=float(d.get("eps", 1e-12)))
        obj.mean_ = mean
        obj.scale_ = scale
        obj.n_channels_ = c
        obj.n_samples_seen_ = int(d.get("n_samples_seen", 0))
        obj.constant_channels_ = tuple(int(i) for i in d.get("constant_channels", []))
        return obj

    # ------------------------------------------------------------------ checks
    def _require_fitted(self, what: str) -> None:
        if not self.is_fitted:
            raise RuntimeError(f"Normaliser.{what}: not fitted yet; call fit(training_features) first")

    @staticmethod
    def _check_2d(x: np.ndarray, what: str) -> np.ndarray:
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim != 2:
            raise ValueError(f"Normaliser.{what}: expected shape (n_samples, n_channels), got {arr.shape}")
        return arr

    def _check_input(self, x: np.ndarray, what: str) -> np.ndarray:
        self._require_fitted(what)
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim not in (1, 2):
            raise ValueError(f"Normaliser.{what}: expected shape (n, C) or (C,), got {arr.shape}")
        c = arr.shape[-1]
        if c != self.n_channels_:
            raise ValueError(
                f"Normaliser.{what}: fitted on {self.n_channels_} channels, got data with {c} channels"
            )
        return arr

    def __repr__(self) -> str:
        state = f"n_channels_={self.n_channels_}" if self.is_fitted else "unfitted"
        return f"Normaliser(eps={self.eps!r}; {state})"

"""Session re-reference of EMG amplitudes: map a later session's amplitude scale onto the calibration's.

Between sessions the electrodes are placed again, so each channel's amplitude changes by a gain
(the simulator: ``x0.6-1.6`` per channel on the crosstalk mixing,
:class:`myocollab.sim.participant.stream.ParticipantStream`; real labs see the same). A model
trained on the calibration session reads the new session's amplitudes on the wrong scale. EMG
labs re-reference instead of retraining: each session starts with the same short standard
movement (reference contractions), and each channel is rescaled so that an amplitude statistic
of that movement matches the calibration session's.

Estimator (per channel ``c``, features ``E`` = the model-rate E_LPF amplitudes of Eq. 2):

* calibration statistic ``r_c = P_p(E_c)`` over the first ``reference_s`` s of the calibration
  recording (its reference movement), stored with the model (:meth:`SessionReference.to_dict`);
* new-session statistic ``n_c = P_p(E_c)`` over the first ``reference_s`` s of the new session
  (the same movement; EMG only, no force labels);
* gain ``g_c = n_c / r_c``; every feature of the new session is divided by ``g_c`` before the
  model's own normaliser.

Assumptions: (a) the shift is a per-channel gain on the amplitude (placement and skin impedance
scale the whole channel; the additive noise floor is small against the reference contraction's
amplitude); (b) both reference stretches are the same standard movement, so the same activity is
compared. A stretch of a random protocol is **not** such a reference: on participant 4 the
amplitude percentiles of the first 10-60 s of a later session estimated the gains no better than
leaving them alone, most candidates far worse (docs/results/force_compare_task.md). Joint-angle sensor offsets are not
estimated. The default percentile was chosen on participant 4's sessions
(``benchmarks/issue12/choose_reref.py``), never on the test participant.

Nothing here reads files; shapes are ``(n_samples, n_channels)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["SessionReference", "reference_window"]

_FORMAT = "myocollab.SessionReference/1"
#: Default percentile of the amplitude statistic: the median, chosen on participant 4
#: (benchmarks/issue12/choose_reref.py: lowest ridge error on sessions 2-3 after re-referencing).
DEFAULT_PERCENTILE: float = 50.0


def reference_window(t: np.ndarray, reference_s: float, what: str = "recording") -> np.ndarray:
    """Boolean mask of the samples in the first ``reference_s`` seconds of ``t``.

    Parameters
    ----------
    t : ndarray, shape (m,), s
        Sample times (model rate), increasing.
    reference_s : float
        Length of the reference stretch, s; > 0 and not longer than the recording.
    what : str
        Name of the recording for messages.

    Returns
    -------
    ndarray of bool, shape (m,)
        True for ``t < t[0] + reference_s``.
    """
    t = np.asarray(t, dtype=np.float64)
    if not (np.isfinite(reference_s) and reference_s > 0):
        raise ValueError(f"reference_s must be a finite number of seconds > 0, got {reference_s}")
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"{what}: needs at least 2 samples for a reference window, got {t.shape}")
    duration = float(t[-1] - t[0])
    if reference_s >= duration:
        raise ValueError(
            f"reference_s = {reference_s:g} s is not shorter than the {what} ({duration:.3f} s): "
            f"nothing would be left to estimate force on"
        )
    return t < t[0] + reference_s


class SessionReference:
    """Per-channel amplitude statistic of the calibration session and the gain map onto it.

    Parameters
    ----------
    percentile : float
        ``p`` of the amplitude statistic, in (0, 100].
    eps : float
        A statistic <= ``eps`` (feature units) counts as a zero-amplitude channel and is refused.

    Attributes
    ----------
    reference_ : ndarray, shape (C,)
        ``P_p`` of each calibration channel (feature units, e.g. mV).
    reference_s_ : float
        Length of the calibration's reference stretch, s (set by :meth:`fit_window`).
    n_channels_ : int
    n_samples_seen_ : int
    channel_names_ : tuple of str
        Names of the channels (for messages; may be empty).
    """

    def __init__(self, percentile: float = DEFAULT_PERCENTILE, eps: float = 1e-9) -> None:
        self.percentile = float(percentile)
        self.eps = float(eps)

    # ------------------------------------------------------------------ statistics
    def statistic(self, x: np.ndarray, what: str = "features") -> np.ndarray:
        """``P_p`` per channel of ``x`` (shape (n, C), finite) -> (C,)."""
        if not (0.0 < self.percentile <= 100.0):
            raise ValueError(f"SessionReference.percentile must be in (0, 100], got {self.percentile}")
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[0] < 1:
            raise ValueError(f"SessionReference: {what} must have shape (n_samples >= 1, n_channels), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            row, col = (int(v) for v in np.argwhere(~np.isfinite(arr))[0])
            raise ValueError(f"SessionReference: {what} is not finite at row {row}, channel {col}")
        return np.asarray(np.percentile(arr, self.percentile, axis=0), dtype=np.float64)

    def _check_nonzero(self, stat: np.ndarray, what: str, names: tuple[str, ...]) -> None:
        bad = np.flatnonzero(~(stat > self.eps))
        if bad.size:
            c = int(bad[0])
            name = names[c] if c < len(names) else f"channel {c}"
            raise ValueError(
                f"SessionReference: {what} channel {name!r} has zero amplitude ({self.percentile:g}th "
                f"percentile {stat[c]:.3g} <= {self.eps:g}): a disconnected electrode cannot be re-referenced"
            )

    def fit_window(self, t: np.ndarray, x: np.ndarray, reference_s: float, channel_names: tuple[str, ...] = (),
                   what: str = "calibration recording") -> SessionReference:
        """:meth:`fit` on the first ``reference_s`` s of the calibration features ``x`` (m, C) at times ``t`` (m,)."""
        mask = reference_window(t, reference_s, what)
        self.fit(np.asarray(x)[mask], channel_names)
        self.reference_s_ = float(reference_s)
        return self

    def gains_window(self, t: np.ndarray, x: np.ndarray, reference_s: float, what: str = "recording") -> np.ndarray:
        """:meth:`gains` of the first ``reference_s`` s of a new session's features ``x`` (m, C) at times ``t``.

        ``reference_s`` must equal the calibration's (the same standard movement is compared).
        """
        stored = getattr(self, "reference_s_", None)
        if stored is not None and abs(float(reference_s) - stored) > 1e-9:
            raise ValueError(
                f"reference_s = {float(reference_s):g} s, but the calibration's reference was taken over "
                f"reference_s = {stored:g} s: use the same standard movement"
            )
        mask = reference_window(t, reference_s, what)
        return self.gains(np.asarray(x)[mask])

    def fit(self, x: np.ndarray, channel_names: tuple[str, ...] = ()) -> SessionReference:
        """Store the calibration statistic of the calibration's reference-movement features (n, C)."""
        stat = self.statistic(x, "calibration features")
        names = tuple(str(n) for n in channel_names)
        if names and len(names) != stat.shape[0]:
            raise ValueError(f"SessionReference.fit: {len(names)} channel_names for {stat.shape[0]} channels")
        self._check_nonzero(stat, "calibration", names)
        self.reference_ = stat
        self.n_channels_ = int(stat.shape[0])
        self.n_samples_seen_ = int(np.asarray(x).shape[0])
        self.channel_names_ = names
        return self

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "reference_")

    def gains(self, x_ref: np.ndarray) -> np.ndarray:
        """Per-channel gains ``g = P_p(x_ref) / reference_`` of a new session.

        Parameters
        ----------
        x_ref : ndarray, shape (n, C)
            Features of the new session's reference stretch (its first ``reference_s`` s).

        Returns
        -------
        ndarray, shape (C,)
            Gains > 0; divide the new session's features by them (:meth:`apply`).
        """
        if not self.is_fitted:
            raise RuntimeError("SessionReference.gains: not fitted; call fit(calibration_features) first")
        arr = np.asarray(x_ref, dtype=np.float64)
        c = arr.shape[-1] if arr.ndim == 2 else -1
        if c != self.n_channels_:
            raise ValueError(
                f"SessionReference: n_channels - the calibration reference has {self.n_channels_} channels, "
                f"the new session's features {c if c >= 0 else arr.shape}"
            )
        stat = self.statistic(arr, "new-session reference features")
        self._check_nonzero(stat, "new-session", self.channel_names_)
        return stat / self.reference_

    @staticmethod
    def apply(x: np.ndarray, gains: np.ndarray) -> np.ndarray:
        """Features of the new session on the calibration scale: ``x / gains`` (x (n, C), gains (C,))."""
        arr = np.asarray(x, dtype=np.float64)
        g = np.asarray(gains, dtype=np.float64)
        if arr.shape[-1:] != g.shape:
            raise ValueError(f"SessionReference.apply: n_channels - features have {arr.shape[-1:]} channels, "
                             f"gains {g.shape}")
        return arr / g

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary (plain floats and lists) of the calibration statistic."""
        if not self.is_fitted:
            raise RuntimeError("SessionReference.to_dict: not fitted")
        return {
            "format": _FORMAT,
            "statistic": "percentile",
            "percentile": self.percentile,
            "eps": self.eps,
            "n_channels": self.n_channels_,
            "n_samples_seen": self.n_samples_seen_,
            "reference_s": getattr(self, "reference_s_", None),
            "channel_names": list(self.channel_names_),
            "reference": [float(v) for v in self.reference_],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SessionReference:
        """Rebuild from :meth:`to_dict` output (validated, each error naming the field)."""
        if not isinstance(d, dict):
            raise ValueError(f"SessionReference.from_dict expects a dict, got {type(d).__name__}")
        if d.get("format") != _FORMAT:
            raise ValueError(f"SessionReference.from_dict: field 'format' must be {_FORMAT!r}, got {d.get('format')!r}")
        for key in ("percentile", "n_channels", "reference"):
            if key not in d:
                raise ValueError(f"SessionReference.from_dict: missing field {key!r}")
        ref = np.asarray(d["reference"], dtype=np.float64)
        c = int(d["n_channels"])
        if ref.shape != (c,):
            raise ValueError(f"SessionReference.from_dict: field 'reference' must have n_channels = {c} values, "
                             f"got {ref.shape}")
        obj = cls(percentile=float(d["percentile"]), eps=float(d.get("eps", 1e-9)))
        if not (0.0 < obj.percentile <= 100.0):
            raise ValueError(f"SessionReference.from_dict: field 'percentile' must be in (0, 100], got {obj.percentile}")
        if not (np.all(np.isfinite(ref)) and np.all(ref > obj.eps)):
            raise ValueError("SessionReference.from_dict: field 'reference' must be finite and > eps")
        names = tuple(str(n) for n in d.get("channel_names", []))
        if names and len(names) != c:
            raise ValueError(f"SessionReference.from_dict: field 'channel_names' must have {c} names, got {len(names)}")
        obj.reference_ = ref
        obj.n_channels_ = c
        obj.n_samples_seen_ = int(d.get("n_samples_seen", 0))
        obj.channel_names_ = names
        if d.get("reference_s") is not None:
            rs = float(d["reference_s"])
            if not (np.isfinite(rs) and rs > 0):
                raise ValueError(f"SessionReference.from_dict: field 'reference_s' must be > 0 s, got {rs}")
            obj.reference_s_ = rs
        return obj

    def __repr__(self) -> str:
        state = f"n_channels_={self.n_channels_}" if self.is_fitted else "unfitted"
        return f"SessionReference(percentile={self.percentile!r}; {state})"

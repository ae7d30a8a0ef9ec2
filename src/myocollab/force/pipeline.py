"""From a :class:`Recording` to the model-rate arrays every force model consumes.

raw EMG (fs) -> ``signals.features.extract_features`` (Eq. 1-2, fs) -> ``signals.features.decimate``
to the model rate; angles and force are decimated by the same rule, so sample ``j`` of every
stream belongs to the same instant ``t[factor - 1 + j * factor]``. Normalisers are the signals
stage's :class:`~myocollab.signals.normalize.Normaliser`; they are fitted on training data only and
saved with the model.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.data.recording import Recording


@dataclass(frozen=True)
class ModelInputs:
    """Model-rate arrays of one recording.

    Attributes
    ----------
    t : ndarray, shape (m,), s
        Times of the model-rate samples.
    features : ndarray, shape (m, C)
        E_LPF amplitudes (Eq. 2), in the EMG's unit (mV for the simulator).
    angles : ndarray, shape (m, A), degrees
        Joint angles (A = 0 when the model or the recording has none).
    force : ndarray, shape (m, K), N, or None
        Measured force, None when the recording has none.
    """

    t: np.ndarray
    features: np.ndarray
    angles: np.ndarray
    force: np.ndarray | None


def feature_config_to_dict(cfg: FeatureConfig) -> dict[str, Any]:
    """JSON-serialisable fields of a :class:`FeatureConfig` (tuples become lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(cfg).items()}


def feature_config_from_dict(d: dict[str, Any]) -> FeatureConfig:
    """Inverse of :func:`feature_config_to_dict`."""
    kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return FeatureConfig(**kwargs)


@dataclass(frozen=True)
class InputSpec:
    """What a trained model expects: names, rates and the feature settings.

    Attributes
    ----------
    emg_names, angle_names, force_names : tuple of str
        Column names seen at training time (``angle_names`` empty for models without angles).
    fs_hz : float
        EMG sample rate the model was trained at, Hz.
    feature_config : FeatureConfig
        Eq. 1-2 settings and model rate.
    """

    emg_names: tuple[str, ...]
    angle_names: tuple[str, ...]
    force_names: tuple[str, ...]
    fs_hz: float
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)

    @property
    def n_channels(self) -> int:
        return len(self.emg_names)

    @property
    def n_angles(self) -> int:
        return len(self.angle_names)

    @property
    def n_forces(self) -> int:
        return len(self.force_names)

    @property
    def decimation(self) -> int:
        """EMG samples per model step."""
        return self.feature_config.decimation(self.fs_hz)

    def to_dict(self) -> dict[str, Any]:
        return {
            "emg_names": list(self.emg_names),
            "angle_names": list(self.angle_names),
            "force_names": list(self.force_names),
            "fs_hz": self.fs_hz,
            "model_rate_hz": self.feature_config.model_rate_hz,
            "feature_config": feature_config_to_dict(self.feature_config),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> InputSpec:
        return cls(
            emg_names=tuple(d["emg_names"]),
            angle_names=tuple(d["angle_names"]),
            force_names=tuple(d["force_names"]),
            fs_hz=float(d["fs_hz"]),
            feature_config=feature_config_from_dict(d["feature_config"]),
        )

    @classmethod
    def from_recording(cls, rec: Recording, feature_config: FeatureConfig, use_angles: bool) -> InputSpec:
        if rec.force is None:
            raise ValueError(f"recording {_label(rec)} has no force column: cannot train a force model on it")
        feature_config.decimation(rec.fs_hz)  # raises on rates that do not nest
        return cls(
            emg_names=tuple(rec.emg_names),
            angle_names=tuple(rec.angle_names) if (use_angles and rec.angles is not None) else (),
            force_names=tuple(rec.force_names),
            fs_hz=rec.fs_hz,
            feature_config=feature_config,
        )

    # ------------------------------------------------------------------ validation
    def check_recording(self, rec: Recording, *, need_force: bool = False) -> None:
        """Refuse a recording whose channels, angles, rate or values do not fit this model.

        Raises
        ------
        ValueError
            With a message naming the recording, the mismatching field and both values.
        """
        lab = _label(rec)
        if rec.fs_hz != self.fs_hz:
            raise ValueError(
                f"recording {lab} is sampled at {rec.fs_hz:g} Hz but the model was trained at "
                f"{self.fs_hz:g} Hz; resample the recording or retrain"
            )
        if tuple(rec.emg_names) != self.emg_names:
            raise ValueError(
                f"recording {lab} has EMG channels {list(rec.emg_names)} but the model was trained on "
                f"{list(self.emg_names)} (same names in the same order are required)"
            )
        if self.n_angles:
            if rec.angles is None:
                raise ValueError(
                    f"recording {lab} has no joint angles but the model needs {list(self.angle_names)}"
                )
            if tuple(rec.angle_names) != self.angle_names:
                raise ValueError(
                    f"recording {lab} has angles {list(rec.angle_names)} but the model was trained on "
                    f"{list(self.angle_names)}"
                )
        if need_force:
            if rec.force is None:
                raise ValueError(f"recording {lab} has no force column {list(self.force_names)}")
            if tuple(rec.force_names) != self.force_names:
                raise ValueError(
                    f"recording {lab} has force axes {list(rec.force_names)} but the model estimates "
                    f"{list(self.force_names)}"
                )
        check_finite(rec.emg, "emg", rec.emg_names, rec.t, lab)
        if self.n_angles and rec.angles is not None:
            check_finite(rec.angles, "angles", rec.angle_names, rec.t, lab)
        if need_force and rec.force is not None:
            check_finite(rec.force, "force", rec.force_names, rec.t, lab)

    def check_chunk(self, emg: np.ndarray, angles: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Validate one streamed chunk; returns (emg (m, C), angles (m, A)) as float64."""
        e = np.asarray(emg, dtype=np.float64)
        if e.ndim == 1 and self.n_channels == 1:
            e = e[:, None]
        if e.ndim != 2 or e.shape[1] != self.n_channels:
            raise ValueError(
                f"EMG chunk has shape {np.shape(emg)} but the model needs (m, {self.n_channels}) "
                f"channels {list(self.emg_names)}"
            )
        if self.n_angles:
            if angles is None:
                raise ValueError(f"the model needs joint angles {list(self.angle_names)} but got None")
            a = np.asarray(angles, dtype=np.float64)
            if a.ndim == 1 and self.n_angles == 1:
                a = a[:, None]
            if a.shape != (e.shape[0], self.n_angles):
                raise ValueError(
                    f"angle chunk has shape {np.shape(angles)} but the model needs ({e.shape[0]}, {self.n_angles})"
                )
        else:
            a = np.zeros((e.shape[0], 0))
        check_finite(e, "emg", self.emg_names, None, "stream chunk")
        check_finite(a, "angles", self.angle_names, None, "stream chunk")
        return e, a


def _label(rec: Recording) -> str:
    meta = rec.meta
    for key in ("path", "source", "session"):
        if meta.get(key):
            return repr(str(meta[key]))
    return "<in memory>"


def check_finite(
    x: np.ndarray, what: str, names: tuple[str, ...], t: np.ndarray | None, label: str
) -> None:
    """Raise ``ValueError`` naming the first sample and column of ``x`` that is NaN or inf."""
    if math.isfinite(float(np.asarray(x).sum())):  # fast path (no temporary): a finite sum has no NaN/inf
        return
    bad = ~np.isfinite(x)
    if bad.any():
        row, col = (int(v) for v in np.argwhere(bad)[0])
        when = f" (t = {t[row]:.4f} s)" if t is not None else ""
        name = names[col] if col < len(names) else f"column {col}"
        raise ValueError(
            f"{label}: {what} is not finite at sample {row}{when}, column {name!r} "
            f"({int(bad.sum())} non-finite values in total); clean or interpolate the data first"
        )


def model_rate_inputs(rec: Recording, spec: InputSpec) -> ModelInputs:
    """Features, angles and force of ``rec`` at the model rate (the batch path).

    Parameters
    ----------
    rec : Recording
        Checked with :meth:`InputSpec.check_recording` by the caller.
    spec : InputSpec
        Supplies the feature settings, decimation and the angle set.
    """
    from myocollab.signals.features import decimate, extract_features

    q = spec.decimation
    feats = extract_features(rec.emg, rec.fs_hz, spec.feature_config)
    e = np.asarray(decimate(feats, q), dtype=np.float64)
    t = np.asarray(decimate(rec.t, q), dtype=np.float64)
    if spec.n_angles and rec.angles is not None:
        a = np.asarray(decimate(rec.angles, q), dtype=np.float64)
    else:
        a = np.zeros((e.shape[0], 0))
    f = None if rec.force is None else np.asarray(decimate(rec.force, q), dtype=np.float64)
    return ModelInputs(t=t, features=e, angles=a, force=f)


class AffineScaler:
    """A column-count-aware wrapper of the signals stage's ``Normaliser``.

    ``Normaliser`` (per-column ``(x - mean) / scale``) does the fitting, both transforms and the
    (de)serialisation; this wrapper only adds the zero-column case (models without angles).
    """

    def __init__(self, normaliser: Any, width: int) -> None:
        self.normaliser = normaliser
        self.width = int(width)

    @classmethod
    def fit(cls, x: np.ndarray) -> AffineScaler:
        from myocollab.signals.normalize import Normaliser

        x = np.asarray(x, dtype=np.float64)
        if x.shape[1] == 0:
            return cls(None, 0)
        return cls(Normaliser().fit(x), x.shape[1])

    def transform(self, x: np.ndarray) -> np.ndarray:
        """x (n, d) -> normalised (n, d)."""
        if self.width == 0:
            return np.zeros((np.shape(x)[0], 0))
        return np.asarray(self.normaliser.transform(x), dtype=np.float64)

    def inverse(self, z: np.ndarray) -> np.ndarray:
        """Normalised (n, d) -> original units."""
        if self.width == 0:
            return np.zeros((np.shape(z)[0], 0))
        return np.asarray(self.normaliser.inverse_transform(z), dtype=np.float64)

    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, scale)``, each shape (width,): :meth:`transform` is ``(x - mean) / scale`` and
        :meth:`inverse` ``z * scale + mean`` (empty arrays when width is 0). For callers that apply
        them in a compiled kernel (the streaming estimator); read-only copies."""
        if self.width == 0:
            mean, scale = np.zeros(0), np.ones(0)
        else:
            mean = np.array(self.normaliser.mean_, dtype=np.float64)
            scale = np.array(self.normaliser.scale_, dtype=np.float64)
        mean.setflags(write=False)
        scale.setflags(write=False)
        return mean, scale

    def to_dict(self) -> dict[str, Any]:
        return {"width": self.width, "normaliser": self.normaliser.to_dict() if self.width else None}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AffineScaler:
        width = int(d["width"])
        if width == 0:
            return cls(None, 0)
        from myocollab.signals.normalize import Normaliser

        norm = Normaliser.from_dict(d["normaliser"])
        if int(getattr(norm, "n_channels_", width)) != width:
            raise ValueError(f"normaliser has {norm.n_channels_} columns, expected {width}")
        return cls(norm, width)


def lag_stack(x: np.ndarray, depth: int) -> np.ndarray:
    """Stack the ``depth`` most recent rows of ``x`` for every step, edge-padded at the start.

    Parameters
    ----------
    x : ndarray, shape (m, d)
    depth : int

    Returns
    -------
    ndarray, shape (m, d, depth)
        ``out[t, :, j] = x[max(t - depth + 1 + j, 0)]``: oldest first, current last (H[t] of Eq. 8).
    """
    x = np.asarray(x)
    m = x.shape[0]
    idx = np.arange(m)[:, None] - (depth - 1) + np.arange(depth)[None, :]
    idx = np.clip(idx, 0, max(m - 1, 0))
    return np.transpose(x[idx], (0, 2, 1))

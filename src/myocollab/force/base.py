"""The estimator interface shared by every force model, and the data preparation they share.

An estimator is built with its hyperparameters only (scikit-learn style). :meth:`fit` learns
the input spec, the normalisers (training data only) and the model, all stored in attributes
with a trailing underscore. :meth:`predict` maps a recording to model-rate force. A streaming
step (:meth:`init_state` / :meth:`step_normalised`) gives the same numbers one model step at a
time; :class:`myocollab.force.streaming.StreamingForceEstimator` wraps it for raw EMG chunks.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.data.recording import Recording
from myocollab.force.pipeline import AffineScaler, InputSpec, ModelInputs, model_rate_inputs
from myocollab.rig import Rig, RigMismatch, Timing, stored_rig


@dataclass(frozen=True)
class ForcePrediction:
    """Model-rate force estimate of one recording.

    Attributes
    ----------
    t : ndarray, shape (m,), s
    force : ndarray, shape (m, K), N
    force_names : tuple of str
    """

    t: np.ndarray
    force: np.ndarray
    force_names: tuple[str, ...]


@dataclass(frozen=True)
class PreparedData:
    """Normalised model-rate training and validation stretches of one or more recordings.

    Attributes
    ----------
    train, val : list of (features (T, C), angles (T, A), force (T, K))
        Normalised arrays, one tuple per chronological stretch.
    """

    train: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    val: list[tuple[np.ndarray, np.ndarray, np.ndarray]]


class ForceEstimator:
    """Base class: learned input spec + normalisers, batch prediction and a streaming step.

    Subclasses set :attr:`name` and :attr:`uses_angles` and implement ``_fit_prepared``,
    ``_predict_normalised``, ``history_len``, ``init_state``, ``step_normalised`` and the
    state (de)serialisation used by :mod:`myocollab.force.io`.
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: Whether the model reads joint angles (when the training data has them).
    uses_angles: ClassVar[bool] = True

    #: Learned at fit time.
    spec_: InputSpec
    scalers_: dict[str, AffineScaler]
    fit_info_: dict[str, Any]

    def __init__(self, *, val_fraction: float = 0.15, seed: int = 0, feature_config: FeatureConfig | None = None):
        self.val_fraction = val_fraction
        self.seed = seed
        self.feature_config = feature_config

    # ------------------------------------------------------------------ parameters
    def get_params(self) -> dict[str, Any]:
        """Hyperparameters as passed to ``__init__`` (``feature_config`` excluded: it lives in the spec)."""
        import inspect

        sig = inspect.signature(type(self).__init__)
        return {
            k: getattr(self, k)
            for k in sig.parameters
            if k not in ("self", "feature_config") and hasattr(self, k)
        }

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "spec_")

    def _require_fitted(self) -> None:
        if not self.is_fitted:
            raise RuntimeError(f"{type(self).__name__} is not fitted; call fit() or load a model first")

    # ------------------------------------------------------------------ data preparation
    def _prepare(self, recordings: Sequence[Recording]) -> PreparedData:
        """Spec from the first recording, checks on all, chronological train/val split per
        recording, normalisers fitted on the training parts only."""
        from myocollab.data.splits import chronological_split

        if isinstance(recordings, Recording):
            recordings = [recordings]
        if not recordings:
            raise ValueError("fit() needs at least one recording")
        fcfg = self.feature_config if self.feature_config is not None else FeatureConfig()
        spec = InputSpec.from_recording(recordings[0], fcfg, self.uses_angles)
        inputs: list[ModelInputs] = []
        for rec in recordings:
            spec.check_recording(rec, need_force=True)
            inputs.append(model_rate_inputs(rec, spec))
        parts: list[tuple[str, ModelInputs]] = []
        for mi in inputs:
            m = mi.t.shape[0]
            if self.val_fraction > 0:
                tr, va, _ = chronological_split(m, (1.0 - self.val_fraction, self.val_fraction, 0.0), 0)
                parts.append(("train", _slice_inputs(mi, tr)))
                parts.append(("val", _slice_inputs(mi, va)))
            else:
                parts.append(("train", mi))
        train_parts = [p for kind, p in parts if kind == "train" and p.t.shape[0] > 0]
        if not train_parts:
            raise ValueError("the training split is empty: the recordings are too short")
        cat_e = np.concatenate([p.features for p in train_parts])
        cat_a = np.concatenate([p.angles for p in train_parts])
        cat_f = np.concatenate([p.force for p in train_parts if p.force is not None])
        scalers = {
            "features": AffineScaler.fit(cat_e),
            "angles": AffineScaler.fit(cat_a),
            "force": AffineScaler.fit(cat_f),
        }
        self.spec_ = spec
        self.scalers_ = scalers
        self.session_reference_: Any = None  # set by fit_session_reference (the calibration's reference block)
        out: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {"train": [], "val": []}
        for kind, p in parts:
            if p.t.shape[0] == 0 or p.force is None:
                continue
            out[kind].append(
                (
                    scalers["features"].transform(p.features),
                    scalers["angles"].transform(p.angles),
                    scalers["force"].transform(p.force),
                )
            )
        self.fit_info_ = {
            "n_recordings": len(recordings),
            "train_steps": int(sum(x[0].shape[0] for x in out["train"])),
            "val_steps": int(sum(x[0].shape[0] for x in out["val"])),
        }
        return PreparedData(train=out["train"], val=out["val"])

    def fit(
        self,
        recordings: Sequence[Recording] | Recording,
        *,
        checkpoint_dir: str | os.PathLike[str] | None = None,
        resume: bool = False,
        progress: bool = False,
    ) -> ForceEstimator:
        """Learn normalisers and model from ``recordings`` (each split chronologically train/val).

        Parameters
        ----------
        recordings : Recording or list of Recording
            Same channels, angles, force axes and rate in all.
        checkpoint_dir : path, optional
            Per-epoch checkpoints (neural models).
        resume : bool
            Continue from the checkpoint in ``checkpoint_dir`` when present.
        progress : bool
            Show a rich progress bar.

        Returns
        -------
        self
        """
        recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
        prepared = self._prepare(recs)
        self._fit_prepared(prepared, checkpoint_dir=checkpoint_dir, resume=resume, progress=progress)
        return self

    # ------------------------------------------------------------------ prediction
    def normalised_inputs(
        self, rec: Recording, *, need_force: bool = False, rereference_s: float = 0.0
    ) -> tuple[ModelInputs, np.ndarray, np.ndarray]:
        """Checked model-rate inputs of ``rec`` and their normalised features and angles.

        With ``rereference_s`` > 0 the features are first re-referenced onto the calibration
        session (:meth:`session_gains`; ``mi.features`` stays the raw amplitudes).
        """
        self._require_fitted()
        self.spec_.check_recording(rec, need_force=need_force)
        mi = model_rate_inputs(rec, self.spec_)
        if mi.t.shape[0] == 0:
            raise ValueError(
                f"recording has {rec.n_samples} samples, fewer than one model step "
                f"({self.spec_.decimation} samples at {self.spec_.fs_hz:g} Hz)"
            )
        feats = mi.features
        if rereference_s:
            from myocollab.signals.rereference import SessionReference

            feats = SessionReference.apply(feats, self.session_gains(mi, rereference_s, _label_of(rec)))
        return mi, self.scalers_["features"].transform(feats), self.scalers_["angles"].transform(mi.angles)

    def fit_session_reference(self, rec: Recording, reference_s: float, **kwargs: Any) -> ForceEstimator:
        """Store the calibration's amplitude statistic over the first ``reference_s`` s of ``rec``.

        ``rec`` is the calibration (training) recording, which starts with the session's
        standard reference movement; ``kwargs`` go to
        :class:`~myocollab.signals.rereference.SessionReference` (e.g. ``percentile``). Saved
        with the model; :meth:`session_gains` compares a later session's first ``reference_s``
        s against it. EMG only: the force of ``rec`` is not read.
        """
        from myocollab.signals.rereference import SessionReference

        self._require_fitted()
        self.spec_.check_recording(rec)
        mi = model_rate_inputs(rec, self.spec_)
        self.session_reference_ = SessionReference(**kwargs).fit_window(
            mi.t, mi.features, float(reference_s), self.spec_.emg_names, _label_of(rec))
        return self

    def session_gains(self, mi: ModelInputs, rereference_s: float, what: str = "recording") -> np.ndarray:
        """Per-channel electrode gains of a new session against the calibration, shape (C,).

        Estimated by :class:`~myocollab.signals.rereference.SessionReference` (stored with the
        model by :meth:`fit_session_reference`) from the features of the first ``rereference_s``
        seconds of ``mi`` (EMG only), which must be as long as the calibration's reference.
        """
        ref = getattr(self, "session_reference_", None)
        if ref is None:
            raise ValueError(
                f"{type(self).__name__}: this model has no stored session reference; fit it with "
                f"fit_session_reference (force train/compare --rereference-s S) to use rereference_s"
            )
        return np.asarray(ref.gains_window(mi.t, mi.features, float(rereference_s), what))

    def predict(self, rec: Recording, *, rereference_s: float = 0.0) -> ForcePrediction:
        """Force estimate of ``rec`` at the model rate.

        ``rereference_s`` > 0: re-reference the features on the first ``rereference_s`` s of
        ``rec`` first (a later session with new electrodes; see :meth:`session_gains`). Those
        seconds are still predicted; leave them out of any score.

        Raises
        ------
        ValueError
            When channels, angles or rate differ from training, or the input holds NaN/inf.
        """
        mi, e, a = self.normalised_inputs(rec, rereference_s=rereference_s)
        y = self._predict_normalised(e, a)
        return ForcePrediction(t=mi.t, force=self.scalers_["force"].inverse(y), force_names=self.spec_.force_names)

    def adjacency(self, angles_deg: np.ndarray) -> np.ndarray | None:
        """Learned adjacency A(theta) for angles (P, A) in degrees -> (P, C, C), or None."""
        return None

    # ------------------------------------------------------------------ subclass API
    def _fit_prepared(
        self,
        data: PreparedData,
        *,
        checkpoint_dir: str | os.PathLike[str] | None,
        resume: bool,
        progress: bool,
    ) -> None:
        raise NotImplementedError

    def _predict_normalised(self, e: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Normalised features (m, C) and angles (m, A) -> normalised force (m, K)."""
        raise NotImplementedError

    @property
    def history_len(self) -> int:
        """Model-rate steps of normalised history the streaming step needs."""
        raise NotImplementedError

    def init_state(self) -> Any:
        """Recurrent state at the start of a recording."""
        raise NotImplementedError

    def step_normalised(self, e_hist: np.ndarray, a_hist: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """One model step.

        Parameters
        ----------
        e_hist : ndarray, shape (history_len, C)
            Normalised features, oldest first, current last (edge-padded at the start).
        a_hist : ndarray, shape (history_len, A)
            Normalised angles, same layout.
        state : from :meth:`init_state` or the previous call.

        Returns
        -------
        force : ndarray, shape (K,), normalised
        state : new state
        """
        raise NotImplementedError

    def streaming_source(self, fs_hz: float | None = None) -> Any:
        """A fresh online estimator of this fitted model (a ForceSource): here
        ``StreamingForceEstimator(self, fs_hz)``; a model with a faster online form of its own
        overrides it (``aga-tgnn-residual``: the sum of its parts' estimators). ``fs_hz`` is
        checked against the model's rate."""
        from myocollab.force.streaming import StreamingForceEstimator

        return StreamingForceEstimator(self, fs_hz)

    def _state_for_save(self) -> dict[str, Any]:
        """Tensors for ``weights.pt``."""
        raise NotImplementedError

    def _extra_config(self) -> dict[str, Any]:
        """Learned, JSON-serialisable structure needed to rebuild the model (beyond hyperparameters)."""
        return {}

    def _restore(self, state: dict[str, Any], extra: dict[str, Any]) -> None:
        """Rebuild the learned model from ``weights.pt`` tensors and :meth:`_extra_config`."""
        raise NotImplementedError

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str], rig: Rig | None = None) -> Path:
        """Write the model directory (see :mod:`myocollab.force.io`) and its ``rig.json``; returns its path.

        ``rig`` (default: :attr:`rig_` when set, else the rig of the input spec's rates with
        default limits and participant) must have the EMG and model rates the model was
        trained at (refused otherwise, naming both). ``rig.json`` is written atomically after
        the directory; a directory without it loads as an old model (see :meth:`load`).
        """
        from myocollab.atomic import write_text_atomic
        from myocollab.force.io import save_model

        self._require_fitted()
        use = rig if rig is not None else getattr(self, "rig_", None)
        use = use if use is not None else spec_rig(self)
        _refuse_disagreement(use.differences(spec_rig(self, use), MODEL_RIG_FIELDS), "the rig given to save()")
        out = save_model(self, path)
        write_text_atomic(Path(out) / RIG_FILE, json.dumps(use.to_dict(), indent=2))
        self.rig_ = use
        return out

    @classmethod
    def load(cls, path: str | os.PathLike[str], rig: Rig | None = None) -> ForceEstimator:
        """Read a model directory written by :meth:`save`; with ``rig``, refuse one trained on another.

        The stored rig (``rig.json``; for a model written before rigs were stored, the rig of
        its input spec's rates, with a ``RigNotice``) is kept in :attr:`rig_`. With ``rig``, a
        model trained at another EMG or model rate is refused (:class:`~myocollab.rig.RigMismatch`
        naming both values): feed it a resampled recording or rebuild the rig instead.
        """
        from myocollab.force.io import load_model

        est = load_model(path)
        if cls is not ForceEstimator and not isinstance(est, cls):
            raise ValueError(f"{path} holds a {est.name!r} model, not {cls.name!r}")
        what = f"force model {path}"
        f = Path(path) / RIG_FILE
        d: Any = None
        if f.is_file():
            try:
                d = json.loads(f.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(f"{f} is not valid JSON ({exc}); the model directory is corrupted") from exc
        stored = stored_rig(d, what=what, default=spec_rig(est))
        _refuse_disagreement(stored.differences(spec_rig(est, stored), MODEL_RIG_FIELDS), str(f))
        est.rig_ = stored
        if rig is not None:
            rig.check(stored, what=what, parts=MODEL_RIG_FIELDS)
        return est


#: The stored rig of a model directory.
RIG_FILE = "rig.json"
#: The rig fields a force model must share with the run that uses it.
MODEL_RIG_FIELDS: tuple[str, ...] = ("timing.emg_fs_hz", "timing.model_rate_hz")


def spec_rig(est: ForceEstimator, base: Rig | None = None) -> Rig:
    """``base`` (default ``Rig()``) with the EMG and model rates of ``est``'s input spec."""
    b = base if base is not None else Rig()
    spec = est.spec_
    fs, model = float(spec.fs_hz), float(spec.feature_config.model_rate_hz)
    try:
        timing = Timing(emg_fs_hz=fs, angle_fs_hz=fs, model_rate_hz=model,
                        control_cycle_s=b.timing.control_cycle_s, physics_step_s=b.timing.physics_step_s)
    except ValueError as exc:
        raise RigMismatch(f"the model's rates (EMG {fs:g} Hz, model {model:g} Hz) do not fit the rig ({exc})") from exc
    return Rig(timing, b.limits, b.participant)


def _refuse_disagreement(diff: list[tuple[str, Any, Any]], what: str) -> None:
    if diff:
        detail = "; ".join(f"{k}: {what} {a:g} vs the model's input spec {b:g}" for k, a, b in diff)
        raise RigMismatch(f"{what} disagrees with the model ({detail})")


def _label_of(rec: Recording) -> str:
    for key in ("path", "source", "session"):
        if rec.meta.get(key):
            return f"recording {str(rec.meta[key])!r}"
    return "recording"


def _slice_inputs(mi: ModelInputs, sl: slice) -> ModelInputs:
    return ModelInputs(
        t=mi.t[sl],
        features=mi.features[sl],
        angles=mi.angles[sl],
        force=None if mi.force is None else mi.force[sl],
    )

"""The MODEL directory: how a trained force estimator is stored and read back.

``MODEL/``
    ``config.json``  format tag and version, model name, hyperparameters, input spec (channel,
    angle and force names, EMG rate, model rate, every FeatureConfig field), learned structure
    (e.g. the FOS terms), training summary and software versions.
    ``normaliser.json``  the training-set normalisers of features, angles and force, and the
    calibration's amplitude statistic ``session_reference`` (:mod:`myocollab.signals.rereference`).
    ``weights.pt``  a ``state_dict`` of tensors only, read with ``torch.load(weights_only=True)``.

Nothing in the directory is executed or unpickled as objects: a corrupted or foreign file gives a
:class:`ModelFileError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.force.base import ForceEstimator
from myocollab.force.pipeline import AffineScaler, InputSpec

FORMAT_TAG = "myocollab-force-model"
FORMAT_VERSION = 2
CONFIG_NAME = "config.json"
NORMALISER_NAME = "normaliser.json"
WEIGHTS_NAME = "weights.pt"


class ModelFileError(ValueError):
    """A model directory is missing, corrupted, foreign or inconsistent."""


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def software_versions() -> dict[str, str]:
    from myocollab import __version__

    return {"myocollab": __version__, "torch": torch.__version__, "numpy": np.__version__}


def save_model(est: ForceEstimator, path: str | os.PathLike[str]) -> Path:
    """Write ``est`` to the directory ``path`` atomically (a half-written model never appears).

    The files are written into a temporary sibling directory that then replaces ``path``.
    """
    est._require_fitted()
    out = Path(path)
    params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in est.get_params().items()}
    info = {k: v for k, v in getattr(est, "fit_info_", {}).items() if k != "history"}
    config = {
        "format": FORMAT_TAG,
        "format_version": FORMAT_VERSION,
        "model": est.name,
        "hyperparameters": params,
        "spec": est.spec_.to_dict(),
        "learned": est._extra_config(),
        "training": info,
        "history": getattr(est, "fit_info_", {}).get("history", []),
        "software": software_versions(),
    }
    norms = {k: v.to_dict() for k, v in est.scalers_.items()}
    ref = getattr(est, "session_reference_", None)
    if ref is not None:  # the calibration's amplitude statistic for --rereference-s (signals.rereference)
        norms["session_reference"] = ref.to_dict()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / CONFIG_NAME).write_text(json.dumps(_jsonable(config), indent=2))
        (tmp / NORMALISER_NAME).write_text(json.dumps(_jsonable(norms), indent=2))
        torch.save(est._state_for_save(), tmp / WEIGHTS_NAME)
        old = None
        if out.exists():
            if not out.is_dir():
                raise ModelFileError(f"{out} exists and is not a directory")
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ModelFileError(f"{path} is missing: not a myocollab force-model directory")
    try:
        obj = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path} is not valid JSON ({exc}); the model directory is corrupted") from exc
    if not isinstance(obj, dict):
        raise ModelFileError(f"{path} must hold a JSON object")
    return obj


def load_model(path: str | os.PathLike[str]) -> ForceEstimator:
    """Read a model directory written by :func:`save_model`.

    Raises
    ------
    ModelFileError
        Missing directory or file, invalid JSON, another format, unknown model name, weights that
        are not a plain tensor ``state_dict`` or do not fit the stored configuration.
    """
    from myocollab.force.registry import ESTIMATORS

    root = Path(path)
    if not root.is_dir():
        raise ModelFileError(f"model directory {root} does not exist")
    cfg = _read_json(root / CONFIG_NAME)
    if cfg.get("format") != FORMAT_TAG:
        raise ModelFileError(f"{root / CONFIG_NAME} is not a myocollab force model (format={cfg.get('format')!r})")
    if int(cfg.get("format_version", -1)) > FORMAT_VERSION:
        raise ModelFileError(
            f"{root} has model format version {cfg.get('format_version')}, newer than this myocollab "
            f"reads ({FORMAT_VERSION}); upgrade myocollab"
        )
    name = cfg.get("model")
    if int(cfg.get("format_version", -1)) < 2 and name == "aga-tgnn":
        # format 1 (before issue 12): "aga-tgnn" was Eq. 8 as printed, angles only through A(theta)
        name = "aga-tgnn-literal"
    if name not in ESTIMATORS:
        raise ModelFileError(f"{root / CONFIG_NAME}: unknown model {name!r}; known: {sorted(ESTIMATORS)}")
    try:
        hp = dict(cfg["hyperparameters"])
        spec = InputSpec.from_dict(cfg["spec"])
        for key in ("lags",):
            if key in hp and isinstance(hp[key], list):
                hp[key] = tuple(hp[key])
        est = ESTIMATORS[name](feature_config=spec.feature_config, **hp)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{root / CONFIG_NAME}: invalid configuration ({exc})") from exc
    norms = _read_json(root / NORMALISER_NAME)
    try:
        scalers = {k: AffineScaler.from_dict(norms[k]) for k in ("features", "angles", "force")}
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{root / NORMALISER_NAME}: invalid normaliser statistics ({exc})") from exc
    for key, width in (("features", spec.n_channels), ("angles", spec.n_angles), ("force", spec.n_forces)):
        if scalers[key].width != width:
            raise ModelFileError(
                f"{root / NORMALISER_NAME}: {key} normaliser has {scalers[key].width} columns, spec has {width}"
            )
    wpath = root / WEIGHTS_NAME
    if not wpath.is_file():
        raise ModelFileError(f"{wpath} is missing")
    try:
        state = torch.load(wpath, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure: not a plain tensor file
        raise ModelFileError(
            f"{wpath} is not a readable weights file (only plain tensor state_dicts are accepted): {exc}"
        ) from exc
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ModelFileError(f"{wpath} must hold a dict of tensors (a state_dict)")
    est.spec_ = spec
    est.scalers_ = scalers
    est.session_reference_ = None  # none stored (or a model from before it existed): re-referencing refused
    if "session_reference" in norms:
        from myocollab.signals.rereference import SessionReference

        try:
            ref = SessionReference.from_dict(norms["session_reference"])
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"{root / NORMALISER_NAME}: invalid session_reference ({exc})") from exc
        if ref.n_channels_ != spec.n_channels:
            raise ModelFileError(
                f"{root / NORMALISER_NAME}: session_reference has {ref.n_channels_} channels, spec has {spec.n_channels}"
            )
        est.session_reference_ = ref
    est.fit_info_ = dict(cfg.get("training", {}))
    try:
        est._restore(state, dict(cfg.get("learned", {})))
    except (KeyError, ValueError, RuntimeError) as exc:
        raise ModelFileError(f"{root}: weights do not fit the stored configuration: {exc}") from exc
    return est

"""Loaders for the real recordings by other labs in ``../shared/data`` (see each SOURCE.md).

None of these sets matches the paper's protocol (six upper-arm muscles, 4 joint angles, 3-D
hand force); they are real-signal checks of the "multi-channel EMG -> 1-D force" path and of
the angle-input path. Each loader returns a validated :class:`Recording` and keeps the dataset's
caveats in ``meta`` (``dataset``, ``license``, ``caveats``) and ``meta["warnings"]``.

* :func:`load_dutra_mat` -- Dutra et al. (2022): 8-ch Myo at 200 Hz + FSR grip force. Raw files:
  force in N through the authors' cubic FSR calibration. Normalised-only files (v1, v3, v4, v9):
  force kept in ``"a.u."`` (0..1, absolute scale lost) with a warning.
* :func:`load_atusa_csv` -- Ghorbani (2021): 8-ch Myo + ATI Mini45 Fz in raw counts, no
  timestamps; the Fz text is parsed with the SOURCE.md recipe.
* :func:`load_jiruifu` -- Fu (2021): 3 Noraxon EMG channels at 2 kHz + elbow angle at 200 Hz,
  aligned onto the EMG clock with :func:`~myocollab.data.align.align_to_clock`. No force.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Literal

import numpy as np

from myocollab.data.align import align_to_clock, overlap
from myocollab.data.csvtable import read_csv_table
from myocollab.data.recording import Recording
from myocollab.data.validate import (
    DEFAULT_VALIDATION,
    RecordingError,
    ValidationConfig,
    check_finite,
    check_time_axis,
    validate_recording,
    with_warnings,
)

#: Myo armband EMG sample rate, Hz (Dutra's folder README; ``Ts = 0.005`` stored in v1).
MYO_FS_HZ: float = 200.0
#: Dutra files that repeat another file's EMG (SOURCE.md caveat 1): file stem -> original.
DUTRA_DUPLICATES: dict[str, str] = {"recording_force_v10_2": "recording_force_v10",
                                    "recording_force_v10_3": "recording_force_v8"}
#: Duration of every Atusa recording, s (repository README: "each file is one 50 s recording").
ATUSA_DURATION_S: float = 50.0
#: Atusa clean Fz reply: status digit '0' then 1-4 digits (SOURCE.md parse recipe).
_ATUSA_FZ = re.compile(r"0(\d{1,4})")

JIRUIFU_EMG_FILES: dict[str, str] = {
    "biceps": "Noraxon Ultium-RT BICEPS BR..csv",
    "brachioradialis": "Noraxon Ultium-RT BRACHIORAD..csv",
    "triceps_lateral": "Noraxon Ultium-RT LAT. TRICEPS.csv",
}
JIRUIFU_ANGLE_FILE = "Noraxon MyoMotion-Joints-Elbow RT-Flexion.csv"


def _sha1(a: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()


def _finish(rec: Recording, src: str, tolerances: ValidationConfig) -> Recording:
    return with_warnings(rec, validate_recording(rec, source=src, tolerances=tolerances))


# ---------------------------------------------------------------------------- Dutra
def dutra_force_n(counts: np.ndarray) -> np.ndarray:
    """The authors' FSR calibration: 10-bit ADC counts -> N.

    ``v = counts * 5 / 1023`` (V), ``F = 0.972 v^3 + 2.016 v^2 + 12.813 v`` (N); read out of
    ``force_n`` in the files where it matches ``Force`` (SOURCE.md).
    """
    v = np.asarray(counts, dtype=np.float64) * 5.0 / 1023.0
    return 0.972 * v**3 + 2.016 * v**2 + 12.813 * v


def load_dutra_mat(path: str | Path, *, tolerances: ValidationConfig = DEFAULT_VALIDATION) -> Recording:
    """Load one ``recording_force_*.mat`` of the Dutra et al. grasping-force set.

    Parameters
    ----------
    path : str or Path
        A ``.mat`` file of ``EMG_force_datalog``.
    tolerances : ValidationConfig
        Validation thresholds.

    Returns
    -------
    Recording
        ``emg`` (n, 8) in Myo raw units (``"a.u."``, -128..127; the normalised files are scaled
        back by 128), ``force`` (n, 1) named ``grip``: N for raw files, ``"a.u."`` (0..1) for the
        normalised-only files v1, v3, v4, v9. 200 Hz, ``t = arange(n) / 200``. ``meta`` holds
        ``myo_entradas`` (the authors' 3 picked channels, 1-based), ``emg_sha1`` (to find
        duplicates) and ``duplicate_of`` for the known duplicates.
    """
    import scipy.io as sio

    p = Path(path)
    src = str(p)
    try:
        m = sio.loadmat(str(p))
    except Exception as e:  # scipy raises several types for non-MAT input
        raise RecordingError(src, f"cannot read MATLAB file: {e}") from e
    for key in ("emg", "Force"):
        if key not in m:
            raise RecordingError(src, f"variable '{key}' missing; is this a Dutra recording_force_*.mat?", column=key)
    emg_raw = np.asarray(m["emg"])
    if emg_raw.ndim != 2 or emg_raw.shape[1] != 8:
        raise RecordingError(src, f"'emg' should be (N, 8), got {emg_raw.shape}", column="emg")
    cnt = np.asarray(m["Force"], dtype=np.float64).ravel()
    if cnt.shape[0] != emg_raw.shape[0]:
        raise RecordingError(src, f"'Force' has {cnt.shape[0]} samples, 'emg' {emg_raw.shape[0]}", column="Force")
    warnings: list[str] = []
    normalised = emg_raw.dtype.kind == "f"
    if normalised:
        emg = emg_raw.astype(np.float64) * 128.0
        if not np.allclose(emg, np.round(emg), atol=1e-6):
            warnings.append(f"{src}: float EMG is not exactly raw/128; kept as emg*128")
        else:
            emg = np.round(emg)
        force = cnt
        force_unit = "a.u."
        warnings.append(f"{src}: normalised-only file: force is 0..1 of an unknown maximum (a.u., not N); "
                        f"do not pool it with newton-calibrated files")
    else:
        emg = emg_raw.astype(np.float64)
        force = dutra_force_n(cnt)
        force_unit = "N"
    n = emg.shape[0]
    stem = p.stem
    meta: dict[str, object] = {
        "source": src,
        "dataset": "dutra-myo-grasp-fsr",
        "citation": "B. G. Dutra et al., Biomed. Signal Process. Control (2022), doi:10.1016/j.bspc.2021.103036",
        "license": "none stated; internal testing with citation only (see SOURCE.md)",
        "session": stem,
        "myo_entradas": [int(c) for c in np.asarray(m.get("Myo_entradas", [])).ravel()],
        "emg_sha1": _sha1(emg.astype(np.int16)),
        "force_calibration": "none (normalised 0..1)" if normalised else
        "v=cnt*5/1023; F=0.972v^3+2.016v^2+12.813v (authors' FSR cubic)",
        "caveats": "forearm grip only; FSR force nonlinear; 8-bit Myo at 200 Hz (no EMG above 100 Hz)",
        "warnings": warnings,
    }
    if stem in DUTRA_DUPLICATES:
        meta["duplicate_of"] = DUTRA_DUPLICATES[stem]
        warnings.append(f"{src}: same EMG as {DUTRA_DUPLICATES[stem]}; dedupe before any train/test split")
    rec = Recording(
        t=np.arange(n) / MYO_FS_HZ,
        emg=emg,
        fs_hz=MYO_FS_HZ,
        force=force[:, None],
        emg_names=tuple(f"emg{i}" for i in range(1, 9)),
        force_names=("grip",),
        units={"emg": "a.u.", "force": force_unit, "t": "s"},
        meta=meta,
    )
    return _finish(rec, src, tolerances)


# ---------------------------------------------------------------------------- Atusa
def parse_atusa_fz(cells: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Parse the Atusa ``Fz`` text column (SOURCE.md recipe).

    A cell that is exactly ``'0'`` followed by 1-4 digits is a clean sensor reply worth those
    digits (counts); anything else (fragments, glued replies) is NaN and then filled by linear
    interpolation over the row index, holding the end values.

    Returns
    -------
    fz : ndarray, shape (n,), counts
    clean : ndarray of bool, shape (n,)
        True where the cell was a clean reply.
    """
    n = len(cells)
    fz = np.full(n, np.nan)
    clean = np.zeros(n, dtype=bool)
    for i, c in enumerate(cells):
        mt = _ATUSA_FZ.fullmatch(c.strip())
        if mt:
            fz[i] = float(mt.group(1))
            clean[i] = True
    if not clean.any():
        raise ValueError("no clean Fz value in the file")
    idx = np.arange(n)
    fz = np.interp(idx, idx[clean], fz[clean])
    return fz, clean


def load_atusa_csv(
    path: str | Path,
    *,
    duration_s: float = ATUSA_DURATION_S,
    repeats: Literal["keep", "interpolate"] = "keep",
    baseline_percentile: float | None = 5.0,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
) -> Recording:
    """Load one ``Dataset/Raw/NN.csv`` of the Atusa grip-force set.

    The file has no timestamps: rows are placed on a uniform clock spanning ``duration_s``
    (about 243 rows/s for 12,150 rows; ``fs_hz = n_rows / duration_s`` is the *nominal row
    rate*, not the Myo's 200 Hz). About 69 % of rows repeat the previous EMG sample (the logger
    re-read the newest Myo packet), so only ~75 new EMG samples arrive per second, irregularly.

    Parameters
    ----------
    path : str or Path
        The CSV file (header ``Fz,emg0,...,emg7``).
    duration_s : float
        Recording length, s.
    repeats : {"keep", "interpolate"}
        ``"keep"``: repeated EMG rows stay as they are (a zero-order hold of the newest packet).
        ``"interpolate"``: each repeated row is replaced by linear interpolation (over the row
        clock) between the surrounding fresh rows, via :func:`align_to_clock`; the first and last
        fresh rows bound it (rows before the first fresh row hold it).
    baseline_percentile : float or None
        Subtract this percentile of Fz per file (the untared, drifting offset); None to keep raw
        counts.
    tolerances : ValidationConfig
        Validation thresholds.

    Returns
    -------
    Recording
        ``emg`` (n, 8) Myo raw units (``"a.u."``), names ``emg0..emg7`` as in the file; ``force``
        (n, 1) named ``fz`` in ``"counts"`` (unsigned, uncalibrated, relative). ``meta`` has
        ``fz_clean_fraction``, ``emg_repeat_fraction``, ``nominal_row_rate_hz``.
    """
    p = Path(path)
    src = str(p)
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    if repeats not in ("keep", "interpolate"):
        raise ValueError(f"repeats must be 'keep' or 'interpolate', got {repeats!r}")
    table = read_csv_table(p)
    emg_cols = [f"emg{i}" for i in range(8)]
    extra = table.require(["Fz", *emg_cols], hint=" (expected the Atusa header Fz,emg0..emg7)")
    if extra:
        raise RecordingError(src, f"unexpected column(s) {extra} for an Atusa file", column=extra[0])
    emg = table.numeric(emg_cols)
    check_finite(emg, emg_cols, source=src, header_lines=1)
    try:
        fz, clean = parse_atusa_fz(table.text_column("Fz"))
    except ValueError as e:
        raise RecordingError(src, str(e), column="Fz") from None
    n = table.n_rows
    fs = n / duration_s
    t = np.arange(n) / fs
    rep = np.zeros(n, dtype=bool)
    rep[1:] = np.all(emg[1:] == emg[:-1], axis=1)
    warnings = [
        f"{src}: {rep.mean() * 100:.0f} % of rows repeat the previous EMG sample (logger re-read the newest "
        f"Myo packet; ~{(~rep).sum() / duration_s:.0f} new EMG samples/s); repeats={repeats!r}",
        f"{src}: no timestamps; uniform row clock assumed at {fs:.4g} rows/s ({n} rows in {duration_s:g} s)",
        f"{src}: Fz is unsigned raw counts (sign lost, uncalibrated); {(~clean).sum()} of {n} rows interpolated",
    ]
    if repeats == "interpolate":
        fresh = ~rep
        tf = t[fresh]
        inside = t <= tf[-1]
        new = emg.copy()
        if tf.shape[0] >= 2:
            new[inside] = align_to_clock(tf, emg[fresh], t[inside], edge_tol=0.0)
        emg = new
    baseline = None
    if baseline_percentile is not None:
        baseline = float(np.percentile(fz, baseline_percentile))
        fz = fz - baseline
    rec = Recording(
        t=t,
        emg=emg,
        fs_hz=fs,
        force=fz[:, None],
        emg_names=tuple(emg_cols),
        force_names=("fz",),
        units={"emg": "a.u.", "force": "counts", "t": "s"},
        meta={
            "source": src,
            "dataset": "atusa-myo-grip-ati",
            "citation": "A. Ghorbani, GrippingForcePrediction (GitHub, 2021), MIT License",
            "license": "MIT (c) 2021 AtusaGhorbani",
            "session": p.stem,
            "nominal_row_rate_hz": fs,
            "duration_s": duration_s,
            "emg_repeat_fraction": float(rep.mean()),
            "emg_repeats": repeats,
            "fz_clean_fraction": float(clean.mean()),
            "fz_baseline_counts": baseline,
            "caveats": "force sign lost, raw counts, drifting offset; no timestamps; forearm grip only",
            "warnings": warnings,
        },
    )
    return _finish(rec, src, tolerances)


# ---------------------------------------------------------------------------- Jiruifu
def _time_value(path: Path) -> tuple[np.ndarray, np.ndarray]:
    table = read_csv_table(path)
    extra = table.require(["time", "value"], hint=" (expected a Noraxon export with header time,value)")
    if extra:
        raise RecordingError(str(path), f"unexpected column(s) {extra}", column=extra[0])
    data = table.numeric(["time", "value"])
    check_finite(data, ["time", "value"], source=str(path), header_lines=1)
    check_time_axis(data[:, 0], source=str(path), time_name="time", header_lines=1)
    return data[:, 0], data[:, 1]


def _find(folder: Path, name: str) -> Path:
    hits = sorted(folder.rglob(name))
    if not hits:
        raise RecordingError(str(folder), f"file {name!r} not found under this folder")
    return hits[0]


def load_jiruifu(folder: str | Path, *, tolerances: ValidationConfig = DEFAULT_VALIDATION) -> Recording:
    """Load the Fu (UpperLimbEstimator) type-2 trial: 3 EMG channels + elbow angle.

    Parameters
    ----------
    folder : str or Path
        The dataset folder (or any folder above the four CSV files; they are found by name).
    tolerances : ValidationConfig
        Validation thresholds.

    Returns
    -------
    Recording
        2 kHz clock of the EMG files, cropped to the span the angle covers (the angle file ends
        4.5 ms earlier); ``emg`` (n, 3) ``biceps, brachioradialis, triceps_lateral`` in mV
        (the export is assumed to be µV, the Noraxon default -- not documented -- and divided by
        1000); ``angles`` (n, 1) ``elbow`` in degrees, linearly interpolated from 200 Hz.
        No force.
    """
    root = Path(folder)
    src = str(root)
    if not root.is_dir():
        raise RecordingError(src, "not a folder")
    clocks, channels = [], []
    for name in JIRUIFU_EMG_FILES.values():
        t, x = _time_value(_find(root, name))
        clocks.append(t)
        channels.append(x)
    t_e = clocks[0]
    for name, t in zip(JIRUIFU_EMG_FILES.values(), clocks, strict=True):
        if t.shape != t_e.shape or not np.array_equal(t, t_e):
            raise RecordingError(src, f"EMG file {name!r} is not on the same clock as the biceps file")
    emg_uv = np.stack(channels, axis=1)
    t_a, ang = _time_value(_find(root, JIRUIFU_ANGLE_FILE))
    start, stop = overlap(t_e, t_a)
    keep = (t_e >= start) & (t_e <= stop)
    t_k = t_e[keep]
    angle = align_to_clock(t_a, ang, t_k)
    fs, _ = check_time_axis(t_k, source=src, cfg=tolerances)
    dropped = int((~keep).sum())
    rec = Recording(
        t=t_k - t_k[0],
        emg=emg_uv[keep] / 1000.0,
        fs_hz=fs,
        angles=angle[:, None],
        emg_names=tuple(JIRUIFU_EMG_FILES),
        angle_names=("elbow",),
        units={"emg": "mV", "angles": "deg", "t": "s"},
        meta={
            "source": src,
            "dataset": "jiruifu-noraxon-elbow-angle",
            "citation": "J. Fu, UpperLimbEstimator (GitHub, 2021), Apache-2.0",
            "license": "Apache-2.0",
            "session": "type2",
            "emg_unit_assumption": "source values taken as uV (Noraxon default, not documented), divided by 1000",
            "angle_source_rate_hz": float(f"{1.0 / float(np.median(np.diff(t_a))):.9g}"),
            "t_start_s": float(t_k[0]),
            "caveats": "no force; one subject, one trial; units and placement undocumented",
            "warnings": [
                f"{src}: EMG units not documented; assumed uV and converted to mV",
                f"{src}: {dropped} EMG sample(s) after the last angle sample dropped",
            ],
        },
    )
    return _finish(rec, src, tolerances)

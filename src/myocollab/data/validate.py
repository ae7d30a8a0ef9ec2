"""Validation of recordings and demonstrations: errors that stop, warnings that are kept.

Every reader ends by calling :func:`validate_recording` (or, for demonstrations, the same
building blocks), so a file from any format is held to the same rules:

Errors (raise :class:`RecordingError`, nothing is returned or written)
    empty recording; NaN/inf in any stream; time stamps that go backwards or repeat; a gap
    longer than ``max_gap_factor`` sample periods (dropped samples); force beyond
    ``force_abs_max_n`` (when force is in N); angles beyond ``angle_abs_max_deg`` (when in deg);
    velocity beyond ``velocity_abs_max_m_s`` (demonstrations).
Warnings (returned, and kept by readers in ``rec.meta["warnings"]``)
    rate jitter above ``jitter_tol``; a stored ``fs_hz`` that disagrees with the time stamps;
    a flat EMG channel (constant for at least ``flat_min_s``); an EMG channel far weaker than the
    others (``weak_ratio``, electrode off); a clipped / saturated channel (more than
    ``clip_fraction`` of samples sitting on its extreme value).
Plausibility warnings (:func:`plausibility_warnings`: the common unit mistakes, each naming the
column and the evidence)
    angles that look like radians (every angle column within +-``radian_max``, in a recording
    whose angles are declared in degrees); an EMG rate below ``emg_min_rate_hz`` (with the rate the
    time column would give if it were in milliseconds); EMG that looks rectified or an envelope
    (every sample of a channel >= 0); EMG amplitudes implausible for mV (every channel's RMS below
    ``emg_rms_min_mv``: volts?; some channel's RMS above ``emg_rms_max_mv``: uV or ADC counts?).

Table-level problems of a CSV file (missing, extra or duplicate columns, non-numeric cells,
truncated last line) are found by :mod:`myocollab.data.csvtable` and raised with the same
exception type.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from myocollab.data.recording import Recording


class RecordingError(ValueError):
    """Invalid recording or demonstration file.

    The message always starts with the file (or source label); ``column``, ``row`` and
    ``time_s`` locate the first offending cell when known.

    Attributes
    ----------
    file : str
        File path or source label.
    column : str or None
        Column (channel) name.
    row : int or None
        1-based data row (sample) number, header lines not counted.
    line : int or None
        1-based line number in a text file (header counted), when the source is a text file.
    time_s : float or None
        Time stamp of that row, s, when known.
    """

    def __init__(
        self,
        file: str,
        message: str,
        *,
        column: str | None = None,
        row: int | None = None,
        line: int | None = None,
        time_s: float | None = None,
    ) -> None:
        self.file = str(file)
        self.column = column
        self.row = row
        self.line = line
        self.time_s = time_s
        self.reason = message
        where = []
        if column is not None:
            where.append(f"column '{column}'")
        if row is not None:
            where.append(f"row {row}")
        if line is not None:
            where.append(f"line {line}")
        if time_s is not None and np.isfinite(time_s):
            where.append(f"t={time_s:.6g} s")
        loc = (" [" + ", ".join(where) + "]") if where else ""
        super().__init__(f"{self.file}{loc}: {message}")


@dataclass(frozen=True)
class ValidationConfig:
    """Tolerances of the validation rules.

    Attributes
    ----------
    max_gap_factor : float
        A step between consecutive time stamps longer than this many nominal sample periods is
        an error (dropped samples). Must be > 1.
    jitter_tol : float
        Warning when ``max |dt - dt_mean| / dt_mean`` exceeds this, dimensionless.
    rate_mismatch_tol : float
        Warning when a stored ``fs_hz`` differs from ``1 / median(dt)`` by more than this
        relative amount.
    flat_min_s : float
        An EMG channel exactly constant (peak-to-peak <= ``flat_ptp``) for at least this long is
        reported flat, s.
    flat_ptp : float
        Peak-to-peak amplitude at or below which a stretch counts as flat, in EMG units.
    weak_ratio : float
        A channel whose standard deviation is below this fraction of the median over channels is
        reported as suspiciously weak (needs >= 3 channels).
    clip_fraction : float
        A channel with more than this fraction of its samples equal to its own minimum or maximum
        is reported clipped/saturated ...
    clip_min_count : int
        ... provided at least this many samples sit there (a single extreme sample of a short
        recording is not clipping).
    force_abs_max_n : float
        Absolute force above this is an error (only checked when ``units["force"] == "N"``), N.
    angle_abs_max_deg : float
        Absolute angle above this is an error (only when ``units["angles"] == "deg"``), deg.
    velocity_abs_max_m_s : float
        Absolute velocity above this is an error (demonstrations), m/s.
    min_samples : int
        Fewer samples than this is an error (empty or truncated file).
    radian_max : float
        Angles declared in degrees that all stay within +-this look like radians (2 pi: a joint
        that moved less than 6.3 degrees in a whole recording is the less likely reading).
    emg_min_rate_hz : float
        An EMG rate below this is reported (too slow for surface EMG, or a time column in ms), Hz.
    emg_rms_min_mv, emg_rms_max_mv : float
        EMG declared in mV whose largest channel RMS is below ``emg_rms_min_mv`` (volts?) or above
        ``emg_rms_max_mv`` (uV, ADC counts?) is reported, mV. Raw surface EMG has an RMS of about
        0.005 mV at rest to a few mV in strong contractions.
    """

    max_gap_factor: float = 1.5
    jitter_tol: float = 0.1
    rate_mismatch_tol: float = 1e-3
    flat_min_s: float = 0.5
    flat_ptp: float = 0.0
    weak_ratio: float = 0.01
    clip_fraction: float = 0.005
    clip_min_count: int = 5
    force_abs_max_n: float = 500.0
    angle_abs_max_deg: float = 360.0
    velocity_abs_max_m_s: float = 5.0
    min_samples: int = 2
    radian_max: float = 2.0 * math.pi
    emg_min_rate_hz: float = 200.0
    emg_rms_min_mv: float = 0.005
    emg_rms_max_mv: float = 50.0

    def __post_init__(self) -> None:
        if not self.max_gap_factor > 1.0:
            raise ValueError(f"ValidationConfig.max_gap_factor must be > 1, got {self.max_gap_factor}")
        for name in ("jitter_tol", "rate_mismatch_tol", "flat_min_s", "weak_ratio", "clip_fraction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ValidationConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.flat_ptp < 0:
            raise ValueError(f"ValidationConfig.flat_ptp must be >= 0, got {self.flat_ptp}")
        for name in ("force_abs_max_n", "angle_abs_max_deg", "velocity_abs_max_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ValidationConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.min_samples < 1:
            raise ValueError(f"ValidationConfig.min_samples must be >= 1, got {self.min_samples}")
        for name in ("radian_max", "emg_min_rate_hz", "emg_rms_min_mv", "emg_rms_max_mv"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ValidationConfig.{name} must be > 0, got {getattr(self, name)}")
        if not self.emg_rms_min_mv < self.emg_rms_max_mv:
            raise ValueError("ValidationConfig needs emg_rms_min_mv < emg_rms_max_mv")


DEFAULT_VALIDATION = ValidationConfig()


def _row_info(i: int, header_lines: int | None) -> dict[str, int | None]:
    """Keyword arguments locating 0-based sample ``i`` (row is 1-based)."""
    return {"row": i + 1, "line": None if header_lines is None else i + 1 + header_lines}


# ---------------------------------------------------------------------------- building blocks
def check_length(n: int, *, source: str, cfg: ValidationConfig = DEFAULT_VALIDATION) -> None:
    """Error when there are fewer than ``cfg.min_samples`` samples."""
    if n == 0:
        raise RecordingError(source, "no data rows (empty file or empty recording)")
    if n < cfg.min_samples:
        raise RecordingError(source, f"only {n} sample(s); at least {cfg.min_samples} are needed")


def check_finite(
    x: np.ndarray,
    names: Sequence[str],
    *,
    source: str,
    t: np.ndarray | None = None,
    header_lines: int | None = None,
) -> None:
    """Error at the first NaN or inf of ``x`` (n, k), naming its column and row."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    bad = ~np.isfinite(x)
    if not bad.any():
        return
    rows, cols = np.nonzero(bad)
    first = int(np.argmin(rows))
    i, j = int(rows[first]), int(cols[first])
    kind = "NaN" if np.isnan(x[i, j]) else "infinite value"
    count = int(bad[:, j].sum())
    raise RecordingError(
        source,
        f"{kind} ({count} non-finite value(s) in this column)",
        column=names[j],
        time_s=None if t is None or not np.isfinite(t[i]) else float(t[i]),
        **_row_info(i, header_lines),
    )


def check_time_axis(
    t: np.ndarray,
    *,
    source: str,
    cfg: ValidationConfig = DEFAULT_VALIDATION,
    time_name: str = "t",
    header_lines: int | None = None,
) -> tuple[float, list[str]]:
    """Check that ``t`` (n,) s is strictly increasing and uniformly sampled.

    Returns
    -------
    fs_hz : float
        ``(n - 1) / (t[-1] - t[0])`` (the mean rate, robust to jitter), rounded to 9 significant
        digits so that clocks built as ``arange(n) / fs`` give back ``fs`` exactly. Gaps are
        judged against the median step.
    warnings : list of str
        Rate-jitter warning, if any.

    Raises
    ------
    RecordingError
        Non-finite, repeated or decreasing time stamps, or a gap above ``cfg.max_gap_factor``.
    """
    t = np.asarray(t, dtype=np.float64)
    check_length(t.shape[0], source=source, cfg=cfg)
    check_finite(t, [time_name], source=source, header_lines=header_lines)
    dt = np.diff(t)
    nonpos = np.nonzero(dt <= 0)[0]
    if nonpos.size:
        i = int(nonpos[0]) + 1
        what = "repeats the previous time stamp" if dt[i - 1] == 0 else "goes back in time"
        raise RecordingError(
            source,
            f"time stamp {what} (previous {t[i - 1]:.9g} s); time must be strictly increasing "
            f"({nonpos.size} such step(s))",
            column=time_name,
            time_s=float(t[i]),
            **_row_info(i, header_lines),
        )
    dt0 = float(np.median(dt))
    gaps = np.nonzero(dt > cfg.max_gap_factor * dt0)[0]
    if gaps.size:
        i = int(gaps[0]) + 1
        missing = dt[i - 1] / dt0 - 1.0
        raise RecordingError(
            source,
            f"gap of {dt[i - 1]:.6g} s after t={t[i - 1]:.9g} s (about {missing:.0f} dropped sample(s) "
            f"at {1.0 / dt0:.6g} Hz; tolerance {cfg.max_gap_factor:g} periods; {gaps.size} gap(s) in total)",
            column=time_name,
            time_s=float(t[i]),
            **_row_info(i, header_lines),
        )
    dt_mean = float((t[-1] - t[0]) / (t.shape[0] - 1))
    fs = float(f"{1.0 / dt_mean:.9g}")
    warnings: list[str] = []
    jitter = float(np.max(np.abs(dt - dt_mean)) / dt_mean)
    if jitter > cfg.jitter_tol:
        warnings.append(
            f"{source}: sample-interval jitter {jitter * 100:.3g} % of the {dt_mean * 1e3:.6g} ms mean period "
            f"(tolerance {cfg.jitter_tol * 100:g} %); treated as uniform at {fs:.6g} Hz"
        )
    return fs, warnings


def check_abs_limit(
    x: np.ndarray,
    names: Sequence[str],
    limit: float,
    *,
    what: str,
    unit: str,
    source: str,
    t: np.ndarray | None = None,
    header_lines: int | None = None,
) -> None:
    """Error at the first sample of ``x`` (n, k) with ``|x| > limit``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    bad = np.abs(x) > limit
    if not bad.any():
        return
    rows, cols = np.nonzero(bad)
    first = int(np.argmin(rows))
    i, j = int(rows[first]), int(cols[first])
    raise RecordingError(
        source,
        f"{what} {x[i, j]:.6g} {unit} is beyond the plausible range +-{limit:g} {unit} "
        f"(wrong units or a sensor fault?)",
        column=names[j],
        time_s=None if t is None else float(t[i]),
        **_row_info(i, header_lines),
    )


def _longest_flat_run(x: np.ndarray, ptp: float) -> tuple[int, int]:
    """(start, length) of the longest run where consecutive samples differ by <= ``ptp``.

    With ``ptp == 0`` this is the longest run of identical values; for ``ptp > 0`` it is a
    cheap proxy for a low-amplitude stretch (step-wise, not a strict peak-to-peak bound).
    """
    same = np.abs(np.diff(x)) <= ptp
    if not same.any():
        return 0, 1
    # run lengths of True in `same`
    padded = np.concatenate(([False], same, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, stops = edges[0::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k] - starts[k]) + 1


def flat_channels(emg: np.ndarray, cfg: ValidationConfig = DEFAULT_VALIDATION) -> list[int]:
    """Indices of the EMG channels of ``emg`` (n, C) that are flat for the whole recording.

    Flat means peak-to-peak <= ``cfg.flat_ptp``, or consecutive samples never differing by more
    than that. ``force train`` refuses such a channel unless told to drop it.
    """
    emg = np.asarray(emg, dtype=np.float64)
    n = emg.shape[0]
    out = []
    for j in range(emg.shape[1]):
        x = emg[:, j]
        if float(np.ptp(x)) <= cfg.flat_ptp or (n >= 2 and _longest_flat_run(x, cfg.flat_ptp)[1] >= n):
            out.append(j)
    return out


def _ranges(x: np.ndarray, names: Sequence[str], cols: Sequence[int]) -> str:
    return ", ".join(f"'{names[j]}' {x[:, j].min():.4g}..{x[:, j].max():.4g}" for j in cols)


def plausibility_warnings(rec: Recording, *, source: str, cfg: ValidationConfig = DEFAULT_VALIDATION) -> list[str]:
    """The common unit mistakes of a recording, as warnings naming the column and the evidence.

    See the module docstring for the rules. Flat channels are left to :func:`emg_quality_warnings`.
    """
    warnings: list[str] = []
    if rec.angles is not None and rec.units.get("angles", "deg") == "deg":
        a = rec.angles
        if float(np.max(np.abs(a))) <= cfg.radian_max and float(np.max(np.ptp(a, axis=0))) > 0:
            warnings.append(
                f"{source}: angle column(s) {_ranges(a, rec.angle_names, range(a.shape[1]))} all stay within "
                f"+-{cfg.radian_max:.3g}, declared in degrees: a joint that moved under {cfg.radian_max:.3g} deg "
                f"in the whole recording is unlikely; radians? (degrees = radians * 180 / pi)"
            )
    fs = rec.fs_hz
    if fs < cfg.emg_min_rate_hz * (1.0 - 1e-9):
        dt = float(np.median(np.diff(rec.t))) if rec.n_samples > 1 else float("nan")
        hint = (
            f"; if time column 't' is in milliseconds the rate is {1000.0 * fs:.6g} Hz (divide t by 1000)"
            if 1000.0 * fs >= cfg.emg_min_rate_hz
            else ""
        )
        warnings.append(
            f"{source}: EMG rate {fs:.6g} Hz (median step {dt:.6g} of time column 't', in s) is below "
            f"{cfg.emg_min_rate_hz:g} Hz, too slow for surface EMG{hint}"
        )
    emg = rec.emg
    flat = set(flat_channels(emg, cfg))
    live = [j for j in range(emg.shape[1]) if j not in flat]
    lo = emg.min(axis=0)
    rect = [j for j in live if lo[j] >= 0.0]
    if rect:
        evidence = ", ".join(
            f"'{rec.emg_names[j]}' min {lo[j]:.4g}, mean {emg[:, j].mean():.4g}" for j in rect
        )
        warnings.append(
            f"{source}: EMG channel(s) {evidence}: every sample >= 0, as in rectified EMG or an envelope "
            f"(or an uncorrected DC offset); the features (Eq. 1-2) expect raw, zero-mean EMG"
        )
    if live and rec.units.get("emg", "mV") == "mV":
        with np.errstate(over="ignore", invalid="ignore"):
            rms = emg[:, live].std(axis=0)
        top = float(np.max(rms))
        if top < cfg.emg_rms_min_mv:
            warnings.append(
                f"{source}: EMG declared in mV but the strongest channel ('{rec.emg_names[live[int(np.argmax(rms))]]}') "
                f"has an RMS of {top:.3g} mV ({top * 1e3:.3g} uV), below {cfg.emg_rms_min_mv:g} mV: "
                f"volts? (mV = V * 1000)"
            )
        elif top > cfg.emg_rms_max_mv:
            big = [live[k] for k in range(len(live)) if rms[k] > cfg.emg_rms_max_mv]
            evidence = ", ".join(f"'{rec.emg_names[j]}' RMS {float(rms[live.index(j)]):.4g}" for j in big)
            warnings.append(
                f"{source}: EMG declared in mV but {evidence} mV is above {cfg.emg_rms_max_mv:g} mV, "
                f"implausible for surface EMG: uV or ADC counts? (mV = uV / 1000)"
            )
    return warnings


def emg_quality_warnings(
    t: np.ndarray,
    emg: np.ndarray,
    names: Sequence[str],
    fs_hz: float,
    *,
    source: str,
    cfg: ValidationConfig = DEFAULT_VALIDATION,
) -> list[str]:
    """Flat, weak and clipped EMG channels, as warning strings (see module docstring)."""
    warnings: list[str] = []
    emg = np.asarray(emg, dtype=np.float64)
    n, c = emg.shape
    min_run = max(2, int(np.ceil(cfg.flat_min_s * fs_hz)))
    with np.errstate(over="ignore", invalid="ignore"):  # absurdly large values: std = inf, no weak check
        std = emg.std(axis=0)
    for j in range(c):
        x = emg[:, j]
        if float(np.ptp(x)) <= cfg.flat_ptp:
            warnings.append(
                f"{source}: EMG channel '{names[j]}' is flat (constant {x[0]:.6g}) for the whole recording "
                f"(electrode off or disconnected?)"
            )
            continue
        if n >= min_run:
            start, length = _longest_flat_run(x, cfg.flat_ptp)
            if length >= min_run:
                whole = length >= n
                span = "the whole recording" if whole else f"{length / fs_hz:.3g} s from t={t[start]:.6g} s"
                warnings.append(
                    f"{source}: EMG channel '{names[j]}' is flat (constant {x[start]:.6g}) for {span} "
                    f"(electrode off or disconnected?)"
                )
                if whole:
                    continue
        lo, hi = float(x.min()), float(x.max())
        if hi > lo:
            for value, side in ((hi, "maximum"), (lo, "minimum")):
                at = x == value
                frac = float(at.mean())
                if frac > cfg.clip_fraction and int(at.sum()) >= cfg.clip_min_count:
                    first = int(np.argmax(at))
                    warnings.append(
                        f"{source}: EMG channel '{names[j]}' looks clipped/saturated: {frac * 100:.3g} % of "
                        f"samples sit at its {side} {value:.6g} (first at t={t[first]:.6g} s)"
                    )
    if c >= 3:
        ref = float(np.median(std))
        if 0 < ref < np.inf:
            for j in range(c):
                if 0 < std[j] < cfg.weak_ratio * ref:
                    warnings.append(
                        f"{source}: EMG channel '{names[j]}' is {std[j] / ref:.2g} times as strong as the median "
                        f"channel (electrode off or poor contact?)"
                    )
    return warnings


# ---------------------------------------------------------------------------- the recording check
def validate_recording(
    rec: Recording,
    *,
    source: str,
    tolerances: ValidationConfig = DEFAULT_VALIDATION,
    header_lines: int | None = None,
) -> list[str]:
    """Check a recording against every rule; raise on errors, return warnings.

    Parameters
    ----------
    rec : Recording
        The recording to check (not modified).
    source : str
        File path or label that starts every message.
    tolerances : ValidationConfig
        Thresholds of the rules.
    header_lines : int, optional
        For text sources: number of lines before the first data row, so that errors also name
        the file line.

    Returns
    -------
    list of str
        Warnings (each starts with ``source``). Readers append them to ``rec.meta["warnings"]``.

    Raises
    ------
    RecordingError
        On the first error found (see the module docstring for the list).
    """
    cfg = tolerances
    check_length(rec.n_samples, source=source, cfg=cfg)
    fs_t, warnings = check_time_axis(rec.t, source=source, cfg=cfg, header_lines=header_lines)
    if abs(fs_t - rec.fs_hz) > cfg.rate_mismatch_tol * rec.fs_hz:
        warnings.append(
            f"{source}: stored rate {rec.fs_hz:.9g} Hz differs from the time stamps' {fs_t:.9g} Hz"
        )
    streams: list[tuple[np.ndarray | None, tuple[str, ...]]] = [
        (rec.emg, rec.emg_names),
        (rec.angles, rec.angle_names),
        (rec.force, rec.force_names),
    ]
    for arr, names in streams:
        if arr is not None:
            check_finite(arr, names, source=source, t=rec.t, header_lines=header_lines)
    if rec.force is not None and rec.units.get("force", "N") == "N":
        check_abs_limit(
            rec.force, rec.force_names, cfg.force_abs_max_n, what="force", unit="N",
            source=source, t=rec.t, header_lines=header_lines,
        )
    if rec.angles is not None and rec.units.get("angles", "deg") == "deg":
        check_abs_limit(
            rec.angles, rec.angle_names, cfg.angle_abs_max_deg, what="angle", unit="deg",
            source=source, t=rec.t, header_lines=header_lines,
        )
    warnings += emg_quality_warnings(rec.t, rec.emg, rec.emg_names, rec.fs_hz, source=source, cfg=cfg)
    warnings += plausibility_warnings(rec, source=source, cfg=cfg)
    return warnings


def _reason(warning: str) -> str:
    """A warning without its leading ``source: `` label."""
    return warning.split(": ", 1)[-1]


def merge_warnings(kept: Sequence[str], new: Sequence[str]) -> list[str]:
    """``kept`` followed by those of ``new`` whose text (after the source label) is not yet kept.

    So re-reading a converted file does not pile up copies of the same warning.
    """
    out = list(kept)
    seen = {_reason(w) for w in out}
    for w in new:
        if _reason(w) not in seen:
            out.append(w)
            seen.add(_reason(w))
    return out


def with_warnings(rec: Recording, warnings: Sequence[str]) -> Recording:
    """``rec`` with ``warnings`` merged into ``meta["warnings"]`` (see :func:`merge_warnings`)."""
    return rec.with_meta(warnings=merge_warnings(rec.meta.get("warnings", []), warnings))

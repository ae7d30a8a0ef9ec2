"""Speed of the EMG feature chain (Eq. 1-2) and of the expert reward step.

Measures, on one thread:

* batch throughput of ``extract_features`` (RMS + LPF, and with the denoiser), and of the
  RMS and LPF stages alone, in scalar samples per second (rows x channels);
* streaming latency of ``StreamingFeatures.process`` for a 50-sample x 6-channel chunk
  (50 ms at 1 kHz: one control cycle), without and with the denoiser;
* ``ExpertReward.step`` latency (one control cycle of the reward).

Numbers are best-of-repeats (the least disturbed run) and medians; the machine load
(``os.getloadavg()``) before and after is recorded beside them because the machine is shared.
Writes ``docs/results/bench_features.json`` and ``.md``.

Run: ``.venv/bin/python benchmarks/bench_features.py [--quick]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from _common import per_call_us  # noqa: E402  (benchmarks/ is on sys.path when a script runs)
from scipy import signal as _sig  # noqa: E402
from scipy.ndimage import uniform_filter1d  # noqa: E402

from myocollab.config import FeatureConfig  # noqa: E402
from myocollab.signals import features as F  # noqa: E402
from myocollab.skill.criteria import SkillCriteria  # noqa: E402
from myocollab.skill.reward import ExpertReward  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"


def _times(fn: Callable[[], object], repeats: int) -> tuple[list[float], list[float]]:
    """Wall-clock and CPU (process) seconds of ``repeats`` calls of ``fn``."""
    fn()  # warm-up (page faults, caches)
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def _summary_rate(n: int, wall: list[float], cpu: list[float]) -> dict[str, float]:
    return {
        "best_wall_msamples_per_s": n / min(wall) / 1e6,
        "median_wall_msamples_per_s": n / statistics.median(wall) / 1e6,
        "best_cpu_msamples_per_s": n / max(min(cpu), 1e-9) / 1e6,
    }


def _summary_us(wall: list[float], cpu: list[float]) -> dict[str, float]:
    return {"best_wall_us": min(wall), "median_wall_us": statistics.median(wall), "best_cpu_us": min(cpu)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="Smaller sizes (smoke run).")
    ap.add_argument("--rows", type=int, default=600_000, help="Rows of the batch benchmark (6 channels; 600000 = 10 min at 1 kHz).")
    args = ap.parse_args()
    rows = 100_000 if args.quick else args.rows
    reps = 3 if args.quick else 7
    calls = 500 if args.quick else 5000

    load_before = os.getloadavg()
    rng = np.random.default_rng(0)
    x = rng.standard_normal((rows, 6))
    fs = 1000.0
    plain = FeatureConfig(denoise=False)
    den = FeatureConfig(denoise=True)
    n_scalar = x.size

    batch: dict[str, dict[str, float]] = {}
    rms = F.moving_rms(x, 64)
    sos = F.Denoiser.from_config(den, fs).sos_
    zi_unit = _sig.sosfilt_zi(sos)

    def scipy_rms_lpf(xx: np.ndarray) -> np.ndarray:
        """The plain scipy reference: causal moving mean of squares, sqrt, Eq. 2 by lfilter."""
        n = plain.rms_window
        ms = uniform_filter1d(xx * xx, size=n, axis=0, origin=(n - 1) // 2, mode="constant")
        return np.asarray(_sig.lfilter([plain.lpf_zeta], [1.0, plain.lpf_zeta - 1.0], np.sqrt(ms), axis=0))

    def scipy_denoise_rms_lpf() -> np.ndarray:
        y, _ = _sig.sosfilt(sos, x, axis=0, zi=zi_unit[:, :, None] * x[0][None, None, :])
        return scipy_rms_lpf(np.asarray(y))

    # same results (so the ratio compares equal work)
    assert np.allclose(scipy_rms_lpf(x[:20000]), F.extract_features(x[:20000], fs, plain), rtol=1e-9, atol=1e-12)
    cases: dict[str, Callable[[], object]] = {
        "rms_lpf": lambda: F.extract_features(x, fs, plain),
        "scipy_rms_lpf (reference)": lambda: scipy_rms_lpf(x),
        "denoise_rms_lpf": lambda: F.extract_features(x, fs, den),
        "scipy_denoise_rms_lpf (reference)": scipy_denoise_rms_lpf,
        "rms_only (moving_rms, the stage function)": lambda: F.moving_rms(x, 64),
        "lpf_only (lowpass, the stage function)": lambda: F.lowpass(rms, 0.00628),
    }
    F.extract_features(x[:100], fs, plain)  # compile / load the kernel before timing
    for name, fn in cases.items():
        batch[name] = _summary_rate(n_scalar, *_times(fn, reps))
    ratios = {
        "rms_lpf_vs_scipy": batch["rms_lpf"]["best_cpu_msamples_per_s"]
        / batch["scipy_rms_lpf (reference)"]["best_cpu_msamples_per_s"],
        "denoise_rms_lpf_vs_scipy": batch["denoise_rms_lpf"]["best_cpu_msamples_per_s"]
        / batch["scipy_denoise_rms_lpf (reference)"]["best_cpu_msamples_per_s"],
    }

    chunk = rng.standard_normal((50, 6))
    stream: dict[str, dict[str, float]] = {}
    for name, cfg in (("no_denoise", plain), ("denoise", den)):
        sf = F.StreamingFeatures(cfg, 6, fs)
        stream[name] = _summary_us(*per_call_us(lambda sf=sf: sf.process(chunk), calls, reps))

    crit = SkillCriteria(
        f_imt_n=np.full(3, 5.0), v_imt_m_s=np.full(3, 1e-3), p_imt_n=np.full(3, 0.5),
        f_imt_overall_n=5.0, v_imt_overall_m_s=1e-3, p_imt_overall_n=0.5, n_demos=1, n_cycles=100, dt_s=0.05,
    )
    rew = ExpertReward(crit)
    fz, vz = rng.normal(size=3), rng.normal(scale=0.01, size=3)
    reward = _summary_us(*per_call_us(lambda: rew.step(fz, vz), calls, reps))

    # calibration: what a trivial numpy call and a plain memory pass cost on this machine right now
    a6 = np.ones(6)
    tiny = _summary_us(*per_call_us(lambda: np.add(a6, a6), calls, reps))
    copy_rate = _summary_rate(n_scalar, *_times(lambda: x.copy(), reps))
    calibration = {"tiny_numpy_call": tiny, "array_copy": copy_rate}

    load_after = os.getloadavg()
    result = {
        "command": ".venv/bin/python benchmarks/bench_features.py" + (" --quick" if args.quick else ""),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "cpu_count": os.cpu_count(),
            "loadavg_before": list(load_before),
            "loadavg_after": list(load_after),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "fast_scipy_kernels (Denoiser.process)": F.FAST_KERNELS,
        },
        "batch": {"rows": rows, "channels": 6, "fs_hz": fs, "repeats": reps, **batch},
        "batch_ratio_vs_scipy_best_cpu": ratios,
        "streaming_50x6": {"calls": calls, "repeats": reps, **stream},
        "expert_reward_step": {"calls": calls, "repeats": reps, **reward},
        "calibration": calibration,
        "targets": {"batch_ratio_vs_scipy": 3.0, "stream_us_per_chunk": 10.0},
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_features.json").write_text(json.dumps(result, indent=2) + "\n")
    md = [
        "# EMG feature and expert-reward benchmark",
        "",
        f"Command: `{result['command']}` ({result['date_utc']}, {os.cpu_count()} cores shared, 1 thread; "
        f"load average before {load_before[0]:.2f}/{load_before[1]:.2f}/{load_before[2]:.2f}, "
        f"after {load_after[0]:.2f}/{load_after[1]:.2f}/{load_after[2]:.2f}; numpy {np.__version__}, "
        f"scipy {scipy.__version__}).",
        "",
        f"Batch, {rows} rows x 6 channels at 1 kHz (M scalar samples/s). Target: >= 3x the plain scipy reference "
        f"measured in this run (`uniform_filter1d` of the squares + `sqrt` + `lfilter`; with the denoiser `sosfilt` "
        f"first). Measured: **{ratios['rms_lpf_vs_scipy']:.2f}x** (RMS+LPF), "
        f"**{ratios['denoise_rms_lpf_vs_scipy']:.2f}x** (denoise+RMS+LPF), CPU-time best.",
        "",
        "| stage | best (wall) | median (wall) | best (CPU time) |",
        "| --- | ---: | ---: | ---: |",
    ]
    md += [
        f"| {k} | {v['best_wall_msamples_per_s']:.1f} | {v['median_wall_msamples_per_s']:.1f} | "
        f"{v['best_cpu_msamples_per_s']:.1f} |"
        for k, v in batch.items()
    ]
    md += ["", "Streaming, one 50-sample x 6-channel chunk (us per call; target <= 10):", "",
           "| case | best (wall) | median (wall) | best (CPU time) |", "| --- | ---: | ---: | ---: |"]
    md += [f"| {k} | {v['best_wall_us']:.1f} | {v['median_wall_us']:.1f} | {v['best_cpu_us']:.1f} |"
           for k, v in stream.items()]
    md += ["", f"ExpertReward.step (its default reading, `skill.reward`): best {reward['best_wall_us']:.1f} us wall, median "
           f"{reward['median_wall_us']:.1f} us, best {reward['best_cpu_us']:.1f} us CPU.", "",
           f"Calibration at the same time: one numpy call on 6 elements (np.add) {tiny['best_cpu_us']:.2f} us CPU; "
           f"copying the batch array {copy_rate['best_cpu_msamples_per_s']:.0f} M samples/s CPU.", "",
           "CPU time counts only the time this process ran, so it is less disturbed by other jobs on the shared "
           "machine than wall time; both are best-of-repeats unless marked median.", ""]
    (OUT / "bench_features.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()

"""Regenerate the issue-14 rows of the README's "Measured speed" table from the results files.

Reads ``docs/results/{bench_features,bench_kernels,bench_compare,runtime_bench,runtime_bench_1ms_60s,bench_env,
bench_env_model,pause_probe_1ms,pause_probe_spin}.json``
and replaces, in ``README.md``, the table rows whose first cell starts with one of the row labels
below (rows of other benchmarks are left alone). Prints the rows.

Run: ``.venv/bin/python benchmarks/speed_rows.py`` (after the benchmarks).
"""

from __future__ import annotations

import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RES = REPO / "docs" / "results"


def _load(name: str) -> dict:  # type: ignore[type-arg]
    return json.loads((RES / name).read_text())


def _case(rb: dict, force: str, cycle_ms: float) -> dict:  # type: ignore[type-arg]
    return next(c for c in rb["cases"] if c["force"] == force and c["cycle_ms"] == cycle_ms)


def _floor() -> str:
    """'; the platform's floor: ...' from ``pause_probe_1ms.json`` (an empty periodic thread) and
    ``pause_probe_spin.json`` (a spinning thread's lost CPU), each where present; '' when neither is."""
    parts = []
    path = RES / "pause_probe_1ms.json"
    if path.exists():
        pp = json.loads(path.read_text())
        runs = pp["runs"]
        over = sum(r["late_over_ms"]["1"] for r in runs)
        secs = sum(r["wakes"] for r in runs) * runs[0]["cycle_ms"] / 1e3
        rt = runs[0]["realtime"]  # stated, not assumed to be the loop row's
        canary = " beside a canary on the other CPU" if "canary" in runs[0] else ""
        parts.append(f"an empty thread on the loop's clock ({rt['policy']} {rt['priority']}, CPUs {rt['cpus']}){canary} "
                     f"woke > 1 ms late {over} times in {secs:.0f} s ({' / '.join(str(r['late_over_ms']['1']) for r in runs)} "
                     f"per run, `pause_probe_1ms.md`, {pp['date_utc'][:16]}Z)")
    path = RES / "pause_probe_spin.json"
    if path.exists():
        sp = json.loads(path.read_text())
        gaps = [g["ms"] for r in sp["runs"] for g in r["gaps"]]
        secs = sum(r["wall_ms"] for r in sp["runs"]) / 1e3
        parts.append(f"a thread spinning on CPU {sp['runs'][0]['cpu']} lost it for > 1 ms {sum(g > 1 for g in gaps)} times in "
                     f"{secs:.0f} s, the longest {max(gaps, default=0):.1f} ms (`pause_probe_spin.md`)")
    return "; the platform's floor: " + "; ".join(parts) if parts else ""


def rows() -> dict[str, str]:
    """Row label -> the full Markdown row."""
    f = _load("bench_features.json")
    k = _load("bench_kernels.json")
    c = _load("bench_compare.json")
    rb = _load("runtime_bench.json")
    r60 = _load("runtime_bench_1ms_60s.json")
    out: dict[str, str] = {}
    lf = f["machine"]["loadavg_before"][0]
    ratio = f["batch_ratio_vs_scipy_best_cpu"]
    b = f["batch"]
    ok = "" if ratio["rms_lpf_vs_scipy"] >= 3.0 else " — **not met**"
    out["batch EMG features"] = (
        f"| batch EMG features (RMS + low-pass), vs plain scipy in the same run | ≥ 3× | "
        f"{ratio['rms_lpf_vs_scipy']:.1f}× ({b['rms_lpf']['best_cpu_msamples_per_s']:.0f} vs "
        f"{b['scipy_rms_lpf (reference)']['best_cpu_msamples_per_s']:.0f} M samples/s); with the denoiser "
        f"{ratio['denoise_rms_lpf_vs_scipy']:.1f}×{ok} (load {lf:.1f}) | `bench_features.md` |"
    )
    s = f["streaming_50x6"]
    ok = "" if s["no_denoise"]["best_cpu_us"] <= 10.0 else " — **not met**"
    ok_d = "" if s["denoise"]["best_cpu_us"] <= 10.0 else " (not met)"
    out["streaming features"] = (
        f"| streaming features, one 50-sample 6-channel chunk | ≤ 10 µs | {s['no_denoise']['best_cpu_us']:.1f} µs{ok}; "
        f"{s['denoise']['best_cpu_us']:.1f} µs with the band-pass/notch{ok_d} (load {lf:.1f}) | `bench_features.md` |"
    )
    st = k["aga_tgnn_step"]["rows"]
    comp = st["compiled NumpyStep.step (numba encoder + LSTM cell)"]
    upd = st["StreamingForceEstimator.update (one model step)"]
    torch_e = st["torch eager ForceNet.step (float32)"]
    lk = k["loadavg_before"][0]
    ok = "" if upd["p99_us"] <= 30.0 else " — **not met**"
    out["AGA-TGNN streaming step"] = (
        f"| AGA-TGNN streaming step, batch 1, one thread | p99 ≤ 30 µs | model step p50 {comp['p50_us']:.1f} / "
        f"p99 {comp['p99_us']:.1f} µs ({torch_e['p50_us'] / comp['p50_us']:.1f}× torch eager); whole update "
        f"(features, normalisers, step) p50 {upd['p50_us']:.0f} / p99 {upd['p99_us']:.0f} µs{ok} (load {lk:.1f}) | "
        f"`bench_kernels.md` |"
    )
    g = k["rows"]["GPRIL act (3 axes)"]
    out["GPRIL prediction per cycle"] = (
        f"| GPRIL prediction per cycle (3 axes) vs scikit-learn `predict` | — | {g['kernel']['best_cpu_us']:.0f} µs vs "
        f"{g['reference']['best_cpu_us']:.0f} µs ({g['speedup_best_cpu']:.0f}×), equal to 1e-9 (load {lk:.1f}) | "
        f"`bench_kernels.md` |"
    )
    ok = "" if c["eval_s_total"] <= 30.0 else " — **not met**"
    out["comparison, 4 controllers"] = (
        f"| comparison, 4 controllers × 30 trials (evaluation) | ≤ 30 s | {c['eval_s_total']:.0f} s{ok} "
        f"({c.get('eval_workers', 1)} process(es) per controller; GPRIL {c['eval_s_per_controller']['GPRIL']:.0f} s, {c['gpril_sklearn_eval_s']:.0f} s with sklearn's predict "
        f"in the same run; load {c['loadavg_start'][0]:.1f}-{c['loadavg_end'][0]:.1f}) | `bench_compare.md` |"
    )
    lr = rb["load_avg_start"][0]
    normal = "aga-tgnn [normal scheduler: reference]"

    def _sched(d: dict, cycle_ms: float) -> str:  # type: ignore[type-arg]
        """'p50 / p99 ms' of the main row, and of the normal-scheduler row when the main rows ran on SCHED_FIFO."""
        a = _case(d, "aga-tgnn", cycle_ms)
        txt = f"p50 {a['compute_ms']['p50']:.2f} / p99 {a['compute_ms']['p99']:.2f} ms"
        if a.get("realtime", {}).get("policy") == "SCHED_FIFO":
            n = next((c for c in d["cases"] if c["force"] == normal and c["cycle_ms"] == cycle_ms), None)
            txt = f"SCHED_FIFO {txt}, {a['deadline_misses']} misses"
            if n is not None:
                txt += (f"; normal scheduler p50 {n['compute_ms']['p50']:.2f} / p99 {n['compute_ms']['p99']:.2f} ms, "
                        f"{n['deadline_misses']} misses")
            txt += f" in {a['cycles']}"
        return txt

    best1 = min(c["compute_ms"]["p99"] for c in rb["cases"] if c["cycle_ms"] == 1.0 and c["force"] in ("aga-tgnn", normal))
    # the target row is the main one (pre-ingest when the results have it), on FIFO or on the normal scheduler
    best50 = min(c["compute_ms"]["p99"] for c in rb["cases"] if c["cycle_ms"] == 50.0 and c["force"] in ("aga-tgnn", normal))
    miss60 = min(c["deadline_misses"] for c in r60["cases"] if c["cycle_ms"] == 1.0 and c["force"] in ("aga-tgnn", normal))
    a60 = _case(r60, "aga-tgnn", 1.0)
    late60 = (f"; of its {a60['deadline_misses']} FIFO misses {a60['deadline_misses_late_start']} late starts (the cycle began "
              f"more than half a cycle after its slot)" if a60.get("deadline_misses_late_start") is not None
              and a60["deadline_misses"] else "")
    ok1 = "" if best1 <= 0.25 and miss60 == 0 else " — **not met**"
    ok50 = "" if best50 <= 0.25 else " — **not met**"
    out["online loop compute at a 1 ms cycle"] = (
        f"| online loop compute at a 1 ms cycle (AGA-TGNN) | p99 ≤ 0.25 ms, 0 misses in 60 s | {_sched(rb, 1.0)}{ok1}; "
        f"60 s run ({r60['date_utc'][:16]}Z): {_sched(r60, 1.0)} (load {lr:.1f} / {r60['load_avg_start'][0]:.1f}; "
        f"the hypervisor's steal time per row in the results files){late60}{_floor()} | `runtime_bench.md` |"
    )
    a50 = _case(rb, "aga-tgnn", 50.0)
    extra50 = ""
    if a50.get("ingest_s"):
        one = next((c for c in rb["cases"] if c["force"] == "aga-tgnn [one pull per cycle: reference]" and c["cycle_ms"] == 50.0), None)
        d2c, iw = a50.get("deadline_to_command_ms"), a50.get("ingest_work_ms")
        extra50 = (f"; with pre-ingest (every {a50['ingest_s'] * 1e3:g} ms and {a50['ingest_lead_s'] * 1e3:g} ms before the slot"
                   + (f", {iw['mean'] * iw['n'] / a50['cycles']:.2f} ms CPU per cycle outside the cycle" if iw else "") + ")"
                   + (f"; slot to command p50 {d2c['p50']:.2f} / p99 {d2c['p99']:.2f} ms" if d2c else "")
                   + (f"; one pull per cycle p50 {one['compute_ms']['p50']:.2f} / p99 {one['compute_ms']['p99']:.2f} ms"
                      if one is not None else ""))
    out["online loop compute at a 50 ms cycle"] = (
        f"| online loop compute at a 50 ms cycle (AGA-TGNN) | p99 ≤ 0.25 ms | {_sched(rb, 50.0)}{ok50}{extra50} (load {lr:.1f}) | "
        f"`runtime_bench.md` |"
    )
    e = _load("bench_env.json")
    em = _load("bench_env_model.json")
    ratio = e.get("env_with_reward_vs_physics_only")
    le = (e.get("load_average_1min_start", e["load_average_1min"]), e["load_average_1min"])
    if ratio is not None:
        r = e["results"]
        ok = "" if ratio >= 0.8 else " — **not met**"
        out["assembly env with the expert reward vs a physics-only loop"] = (
            f"| assembly env with the expert reward vs a physics-only loop (same run) | ≥ 0.8× | {ratio:.2f}×{ok} "
            f"({r['true+expert_reward']['steps_per_s']:.0f} vs {e['physics_only_reference']['steps_per_s']:.0f} steps/s CPU; "
            f"without the reward {r['true']['steps_per_s']:.0f}; load {le[0]:.1f}-{le[1]:.1f}) | `bench_env.md` |"
        )
    if "cpu_us_per_step" in em:
        parts = em["cpu_us_per_step"]
        ok = "" if em["steps_per_s_cpu"] >= 2000 else " — **not met** (issue 14)"
        est_us = next(v for k, v in parts.items() if k.startswith("force estimator"))
        syn_us = next(v for k, v in parts.items() if k.startswith("EMG/angle synthesis"))
        out["assembly env, EMG path with a trained AGA-TGNN"] = (
            f"| assembly env, EMG path with a trained AGA-TGNN | ≥ 500 (issue 14: ≥ 2000) | {em['steps_per_s_cpu']:.0f}{ok}; "
            f"per step {est_us:.0f} µs estimator, {syn_us:.0f} µs EMG synthesis (load {em['load_average_start']:.1f}) | "
            f"`bench_env_model.md` |"
        )
    return out


def main() -> None:
    new = rows()
    readme = REPO / "README.md"
    lines = readme.read_text().split("\n")
    done = set()
    for i, line in enumerate(lines):
        for key, row in new.items():
            if line.startswith(f"| {key}"):
                lines[i] = row
                done.add(key)
    # labels not in the table yet go after the 1 ms loop row
    missing = sorted((k for k in new if k not in done), key=lambda k: "GPRIL" in k)  # the 50 ms loop row first
    if missing:
        anchor = next(i for i, line in enumerate(lines) if line.startswith("| online loop compute at a 1 ms cycle"))
        for k in reversed(missing):
            lines.insert(anchor + 1, new[k])
    readme.write_text("\n".join(lines))
    print("\n".join(new.values()))


if __name__ == "__main__":
    main()

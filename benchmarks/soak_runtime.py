"""Soak test of the online loop: real LSL on loopback, a real force model, recording on, for minutes.

A ``myocollab stream simulate`` subprocess publishes a simulated participant (free guiding);
this process runs the 50 ms loop with the AGA-TGNN streaming estimator (a small model fitted
here on a simulated session unless ``--model`` is given), the ADC controller, the fuzzy
classifier, the safety layer, both LSL outlets and the HDF5 recorder. It counts deadline
misses and samples memory every 10 s — RSS from /proc and Python's allocated block count
(``sys.getallocatedblocks``), both O(1) to read — then replays the recorded
session and checks it reproduces the logged outputs. tracemalloc is not used during the soak:
it hooks every allocation and slowed the torch forward pass of the estimator ~10x here
(compute p50 2.1 -> 22.6 ms), which would turn the soak into a test of tracemalloc.

    LSLAPICFG=lsl_api.cfg .venv/bin/python benchmarks/soak_runtime.py --minutes 10

Writes ``docs/results/runtime_soak.json`` and ``docs/results/runtime_soak.md``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("LSLAPICFG", str(REPO / "lsl_api.cfg"))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from myocollab.runtime.config import ForceConfig, RuntimeConfig, StreamConfig  # noqa: E402
from myocollab.runtime.safety import OperatorStop  # noqa: E402
from myocollab.runtime.session import open_live_session  # noqa: E402


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def fit_model(out_dir: Path, seconds: float = 60.0) -> Path:
    from myocollab.force.io import save_model
    from myocollab.force.registry import make_estimator
    from myocollab.sim.participant import Participant

    rec = Participant(0).simulate_session(seconds, 0)
    est = make_estimator("aga-tgnn", epochs=3).fit(rec)
    return save_model(est, out_dir)


def offline_memory(n_cycles: int, out: Path) -> None:
    """Recorder memory over many cycles on a fake clock (as fast as possible, no LSL, no model)."""
    from myocollab.runtime.clock import FakeClock
    from myocollab.runtime.config import ControllerConfig, config_to_json
    from myocollab.runtime.factory import NullForceSource, build_controller
    from myocollab.runtime.loop import OnlineLoop
    from myocollab.runtime.recorder import SessionRecorder
    from myocollab.runtime.robot import KinematicRobot
    from myocollab.runtime.sources import ArraySource
    from myocollab.sim.participant import Participant

    rec = Participant(0).simulate_session(30.0, 0)
    work = Path(tempfile.mkdtemp(prefix="myocollab_soakmem_"))
    rows = []
    for with_recorder in (False, True):
        clock = FakeClock()
        ctrl, _ = build_controller(ControllerConfig(), 0.05, 0.02)
        recorder = (
            SessionRecorder(work / "s.h5", {"emg": 6, "angles": 4, "force": 3}, config_to_json(RuntimeConfig()), 0.05, 20)
            if with_recorder
            else None
        )
        loop = OnlineLoop(
            emg=ArraySource(rec.emg, 1000.0, clock, loop=True),
            angles=ArraySource(rec.angles, 1000.0, clock, loop=True),
            force_stream=ArraySource(rec.force, 1000.0, clock, loop=True),
            force_source=NullForceSource(),
            controller=ctrl,
            classifier=None,  # its cost is irrelevant to memory and would triple the run time
            robot=KinematicRobot(clock),
            clock=clock,
            cycle_s=0.05,
            recorder=recorder,
        )
        curve = []

        def on_cycle(result, curve=curve) -> None:  # type: ignore[no-untyped-def]
            if result.record.cycle % 5000 == 4999:
                curve.append([result.record.cycle + 1, round(rss_mb(), 2), sys.getallocatedblocks()])

        loop.run(n_cycles=n_cycles, on_cycle=on_cycle)
        rows.append({"recorder": with_recorder, "curve": curve})
    import shutil

    shutil.rmtree(work, ignore_errors=True)
    cmd = f".venv/bin/python benchmarks/soak_runtime.py --offline-cycles {n_cycles}"
    out.with_suffix(".json").write_text(json.dumps({"command": cmd, "rows": rows}, indent=2))
    lines = [
        "# Runtime memory over many cycles (fake clock, in-process)",
        "",
        f"Command: `{cmd}` ({time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}). The 50 ms loop "
        "(force-sensor stream, ADC, safety, kinematic robot; no fuzzy classifier) on a fake clock, with and without the "
        "HDF5 recorder; RSS (MB) and Python allocated blocks every 5000 cycles (5000 cycles = 250 s of "
        "session time).",
        "",
        "| recorder | " + " | ".join(str(c[0]) for c in rows[0]["curve"]) + " |",
        "| --- |" + " --- |" * len(rows[0]["curve"]),
    ]
    for r in rows:
        lines.append(f"| {'on' if r['recorder'] else 'off'} RSS | " + " | ".join(f"{c[1]:.1f}" for c in r["curve"]) + " |")
        lines.append(f"| {'on' if r['recorder'] else 'off'} blocks | " + " | ".join(str(c[2]) for c in r["curve"]) + " |")
    lines.append("")
    out.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--model", type=Path, default=None, help="saved force model (default: fit a small AGA-TGNN)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "runtime_soak")
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--offline-cycles", type=int, default=0, help="only the fake-clock memory run of this many cycles")
    args = ap.parse_args()
    if args.offline_cycles:
        offline_memory(args.offline_cycles, REPO / "docs" / "results" / "runtime_soak_memory")
        return
    import signal

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # run the finally below: end the publisher
    torch.set_num_threads(1)
    work = Path(tempfile.mkdtemp(prefix="myocollab_soak_"))
    t_fit = time.perf_counter()
    model = args.model or fit_model(work / "model")
    t_fit = time.perf_counter() - t_fit
    prefix = f"soak{uuid.uuid4().hex[:6]}_"
    seconds = args.minutes * 60.0
    pub = subprocess.Popen(
        [sys.executable, "-m", "myocollab", "stream", "simulate", "--seconds", str(seconds + 60), "--prefix", prefix, "--seed", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        base = RuntimeConfig()
        lsl = replace(
            base.lsl,
            emg=StreamConfig(prefix + "myocollab_emg", "EMG", 6),
            angles=StreamConfig(prefix + "myocollab_angles", "Angles", 4),
            force_sensor=StreamConfig(prefix + "myocollab_force_sensor", "Force", 3),
            force_outlet=prefix + "force_est",
            velocity_outlet=prefix + "vel",
            resolve_timeout_s=30.0,
        )
        cfg = replace(base, lsl=lsl, force=ForceConfig(kind="model", model_path=str(model)))
        record = work / "soak_session.h5"
        session = open_live_session(cfg, operator=OperatorStop(), record_path=record)
        samples: list[dict[str, float]] = []
        t_start = time.perf_counter()
        next_sample = [t_start]

        def on_cycle(result) -> None:  # type: ignore[no-untyped-def]
            now = time.perf_counter()
            if now >= next_sample[0]:
                samples.append(
                    {
                        "t_s": now - t_start,
                        "rss_mb": rss_mb(),
                        "py_blocks": float(sys.getallocatedblocks()),
                    }
                )
                next_sample[0] += 10.0

        stats = session.loop.run(duration_s=seconds, on_cycle=on_cycle, **cfg.run_options())  # as `runtime run`
        wall = time.perf_counter() - t_start
        session.close()
    finally:
        pub.terminate()
        try:
            pub.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pub.kill()
    summ = stats.summary()
    t = np.array([s["t_s"] for s in samples])
    rss = np.array([s["rss_mb"] for s in samples])
    blocks = np.array([s["py_blocks"] for s in samples])
    after = t >= 60.0  # after the first minute (imports, buffers, caches settle)
    slope_rss = float(np.polyfit(t[after], rss[after], 1)[0] * 60) if after.sum() > 2 else float("nan")
    slope_bl = float(np.polyfit(t[after], blocks[after], 1)[0] * 60) if after.sum() > 2 else float("nan")
    result = {
        "command": f"LSLAPICFG=lsl_api.cfg .venv/bin/python benchmarks/soak_runtime.py --minutes {args.minutes:g}",
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_avg_end": os.getloadavg()},
        "minutes": args.minutes,
        "wall_s": wall,
        "model_fit_s": t_fit,
        "pipeline": "LSL loopback (stream simulate, free guiding) -> AGA-TGNN streaming estimator -> fuzzy -> ADC -> safety -> kinematic robot; outlets + HDF5 recorder on",
        "loop": summ,
        "memory": {
            "samples": samples,
            "rss_mb_first": float(rss[0]) if len(rss) else None,
            "rss_mb_last": float(rss[-1]) if len(rss) else None,
            "rss_slope_mb_per_min_after_1min": slope_rss,
            "py_blocks_first": float(blocks[0]) if len(blocks) else None,
            "py_blocks_last": float(blocks[-1]) if len(blocks) else None,
            "py_blocks_slope_per_min_after_1min": slope_bl,
            "gc_collections": gc.get_stats(),
        },
        "record_file_mb": record.stat().st_size / 2**20,
    }
    if not args.no_replay:
        from myocollab.runtime.replay import replay_session

        t0 = time.perf_counter()
        res = replay_session(str(record))
        result["replay"] = {"n_cycles": res.n_cycles, "max_abs_diff": res.max_abs_diff, "ok_1e-6": res.ok(1e-6), "wall_s": time.perf_counter() - t0}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2))
    comp, work_ms, jit = summ["compute_ms"], summ["cycle_work_ms"], summ["wake_jitter_ms"]
    assert isinstance(comp, dict) and isinstance(work_ms, dict) and isinstance(jit, dict)
    lines = [
        "# Runtime soak",
        "",
        f"Command: `{result['command']}` (run {result['date_utc']}, {os.cpu_count()} shared CPUs; "
        f"load average at the end {', '.join(f'{x:.1f}' for x in os.getloadavg())}).",
        "",
        f"Pipeline: {result['pipeline']}. Cycle 50 ms, {summ['cycles']} cycles in {wall:.0f} s.",
        "",
        "| quantity | value |",
        "| --- | --- |",
        f"| deadline misses | {summ['deadline_misses']} |",
        f"| skipped slots | {summ['skipped_slots']} |",
        f"| cycles with a safety stop | {summ['stopped_cycles']} ({summ['flag_counts'] or 'none'}) |",
        f"| compute (start -> command sent) p50 / p99 / max | {comp['p50']:.3f} / {comp['p99']:.3f} / {comp['max']:.3f} ms |",
        f"| whole cycle work (incl. recorder, outlets) p50 / p99 / max | {work_ms['p50']:.3f} / {work_ms['p99']:.3f} / {work_ms['max']:.3f} ms |",
        f"| wake-up lateness p50 / p99 / max | {jit['p50']:.3f} / {jit['p99']:.3f} / {jit['max']:.3f} ms |",
        f"| RSS first / last sample | {result['memory']['rss_mb_first']:.1f} / {result['memory']['rss_mb_last']:.1f} MB |",
        f"| RSS slope after the first minute | {slope_rss:+.3f} MB/min |",
        f"| Python allocated blocks first / last | {blocks[0]:.0f} / {blocks[-1]:.0f} (slope after 1 min {slope_bl:+.0f}/min) |",
        f"| session file | {result['record_file_mb']:.1f} MB |",
    ]
    if "replay" in result:
        rp = result["replay"]
        lines.append(
            f"| replay of the session | {rp['n_cycles']} cycles in {rp['wall_s']:.1f} s, max diff "
            f"{max(rp['max_abs_diff'].values()):.3g} (ok to 1e-6: {rp['ok_1e-6']}) |"
        )
    lines += ["", "Percentiles come from the loop's log-spaced histogram (bins ~5 % wide, upper edge reported).", ""]
    args.out.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))
    import shutil

    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()

"""What a cycle costs after the thread waited: back to back, after a spin, after a sleep.

The online loop (force stream, fuzzy classifier, ADC, safety, kinematic robot; no model, no LSL)
is stepped on a fake clock that advances one 1 ms cycle per step, so every step does the same
work. Between steps the thread either does nothing, spins on ``perf_counter`` for ``--wait-ms``,
or sleeps for ``--wait-ms``; only ``loop.step()`` is timed. If the step is dearer after a wait, the
difference is the cost of cold caches (and, in a virtual machine, of the host's scheduling), not
of the loop's arithmetic.

    .venv/bin/python benchmarks/bench_cycle_idle.py [--steps 3000] [--wait-ms 0.9] [--repeats 3]

Writes ``docs/results/runtime_idle_effect.{json,md}``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import ControllerConfig
from myocollab.runtime.factory import NullForceSource, build_controller
from myocollab.runtime.loop import OnlineLoop
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.sources import ArraySource

REPO = Path(__file__).resolve().parents[1]


def build(cycle_s: float) -> tuple[OnlineLoop, FakeClock]:
    rng = np.random.default_rng(0)
    n = 20000
    clock = FakeClock(0.0)
    emg = np.abs(rng.normal(size=(n, 6))) * 0.1
    ang = np.column_stack([90 + 10 * np.sin(np.arange(n) / 500.0)] + [np.zeros(n)] * 3)
    force = rng.normal(size=(n, 3)) * 3
    ctrl, clf = build_controller(ControllerConfig(), cycle_s, 0.02)
    loop = OnlineLoop(
        emg=ArraySource(emg, 1000.0, clock, 0.0, "emg", loop=True),
        angles=ArraySource(ang, 1000.0, clock, 0.0, "angles", loop=True),
        force_stream=ArraySource(force, 1000.0, clock, 0.0, "force", loop=True),
        force_source=NullForceSource(), controller=ctrl, classifier=clf, robot=KinematicRobot(clock),
        clock=clock, cycle_s=cycle_s,
    )
    return loop, clock


def measure(mode: str, wait_s: float, steps: int, cycle_s: float = 1e-3) -> dict[str, float]:
    """Per-step wall time of ``loop.step()`` (us) with ``mode`` in {"none", "spin", "sleep"} between steps."""
    loop, clock = build(cycle_s)
    for _ in range(200):
        clock.advance(cycle_s)
        loop.step()
    gc.collect()
    gc.disable()
    pc = time.perf_counter
    ts = np.empty(steps)
    try:
        for i in range(steps):
            if mode == "spin":
                end = pc() + wait_s
                while pc() < end:
                    pass
            elif mode == "sleep":
                time.sleep(wait_s)
            clock.advance(cycle_s)
            t = pc()
            loop.step()
            ts[i] = pc() - t
    finally:
        gc.enable()
    us = ts * 1e6
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)), "mean_us": float(us.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--wait-ms", type=float, default=0.9)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "runtime_idle_effect")
    args = ap.parse_args()
    load0 = os.getloadavg()
    rows: list[dict[str, object]] = []
    for r in range(args.repeats):  # interleaved, so a change of the host's load hits every mode alike
        for mode in ("none", "spin", "sleep"):
            res = measure(mode, args.wait_ms * 1e-3, args.steps)
            rows.append({"repeat": r, "mode": mode, **res})
            print(f"repeat {r} {mode:5s}: p50 {res['p50_us']:.1f} us p99 {res['p99_us']:.1f} us", flush=True)
    load1 = os.getloadavg()
    out = {
        "command": "nice -n 5 .venv/bin/python benchmarks/bench_cycle_idle.py " + " ".join(sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "load_avg_start": load0, "load_avg_end": load1, "wait_ms": args.wait_ms, "steps": args.steps, "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(out, indent=2))
    med = {m: float(np.median([float(r["p50_us"]) for r in rows if r["mode"] == m])) for m in ("none", "spin", "sleep")}  # type: ignore[arg-type]
    lines = [
        "# One online-loop cycle after the thread waited (cold-cache effect)",
        "",
        f"Command: `{out['command']}` ({out['date_utc']}; load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end).",
        "",
        f"`loop.step()` of a 1 ms loop (force stream, fuzzy classifier, ADC, safety, kinematic robot) on a fake clock, "
        f"{args.steps} steps per row; between steps nothing, a {args.wait_ms:g} ms spin on `perf_counter`, or a "
        f"{args.wait_ms:g} ms sleep. Only the step is timed (wall, us). Modes interleaved over {args.repeats} repeats.",
        "",
        "| repeat | between steps | p50 us | p99 us | mean us |",
        "| ---: | --- | ---: | ---: | ---: |",
    ]
    for row in rows:
        lines.append(f"| {row['repeat']} | {row['mode']} | {row['p50_us']:.1f} | {row['p99_us']:.1f} | {row['mean_us']:.1f} |")
    lines += ["", f"Median of the p50s: back to back {med['none']:.1f} us, after a spin {med['spin']:.1f} us "
              f"({med['spin'] / med['none']:.1f}x), after a sleep {med['sleep']:.1f} us ({med['sleep'] / med['none']:.1f}x).", ""]
    args.out.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()

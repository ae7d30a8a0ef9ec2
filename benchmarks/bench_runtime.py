"""Cycle compute latency of the online loop at 50 ms and at 1 ms cycles.

In-process (no LSL, so the numbers are the loop's own computation): a simulated participant's
session is paced into the loop by ``ArraySource`` on the real clock (``PerfClock``); each cycle
runs input vetting, the force source, Delta F, the fuzzy sub-motion classifier, ADC, the safety
layer and the (kinematic) robot. Compute latency = from the cycle's start to the command being
sent (exact per-cycle values, not histogram bins). Three force sources:

* ``stream``  - the newest sample of a force stream (no model: the loop's own overhead);
* ``fos``     - the FOS estimator (fast linear baseline);
* ``aga-tgnn`` - the paper's AGA-TGNN (small, 3 training epochs; speed does not depend on accuracy);
* ``stream`` without the fuzzy sub-motion classifier, to show its share.

    .venv/bin/python benchmarks/bench_runtime.py

Writes ``docs/results/runtime_bench.json`` and ``docs/results/runtime_bench.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from myocollab.runtime.clock import PerfClock
from myocollab.runtime.config import ControllerConfig
from myocollab.runtime.factory import NullForceSource, build_controller
from myocollab.runtime.loop import STAGES, OnlineLoop
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.sources import ArraySource

REPO = Path(__file__).resolve().parents[1]


def run_case(rec, force_kind: str, model, cycle_s: float, seconds: float, classify: bool = True) -> dict[str, object]:  # type: ignore[no-untyped-def]
    from myocollab.force.streaming import StreamingForceEstimator

    clock = PerfClock()
    t0 = clock.now() + 0.01
    ctrl, classifier = build_controller(ControllerConfig(), cycle_s, 0.02)
    force_stream = ArraySource(rec.force, rec.fs_hz, clock, t0, "force", loop=True) if force_kind == "stream" else None
    loop = OnlineLoop(
        emg=ArraySource(rec.emg, rec.fs_hz, clock, t0, "emg", loop=True),
        angles=ArraySource(rec.angles, rec.fs_hz, clock, t0, "angles", loop=True),
        force_stream=force_stream,
        force_source=NullForceSource() if model is None else StreamingForceEstimator(model),
        controller=ctrl,
        classifier=classifier if classify else None,
        robot=KinematicRobot(clock),
        clock=clock,
        cycle_s=cycle_s,
    )
    comp: list[float] = []
    stage: list[np.ndarray] = []

    def on_cycle(result) -> None:  # type: ignore[no-untyped-def]
        comp.append(result.record.compute_s)
        stage.append(np.diff(result.record.t_stage_s))

    clock.sleep_until(t0)
    stats = loop.run(duration_s=seconds, on_cycle=on_cycle)
    c = np.array(comp[1:]) * 1e3  # the first cycle carries start-up effects
    st = np.array(stage[1:]) * 1e3
    return {
        "force": force_kind if classify else f"{force_kind} (no fuzzy classifier)",
        "cycle_ms": cycle_s * 1e3,
        "cycles": stats.cycles,
        "deadline_misses": stats.deadline_misses,
        "skipped_slots": stats.skipped_slots,
        "compute_ms": {
            "p50": float(np.percentile(c, 50)),
            "p99": float(np.percentile(c, 99)),
            "max": float(c.max()),
            "mean": float(c.mean()),
        },
        "stage_p50_ms": {name: float(np.percentile(st[:, i], 50)) for i, name in enumerate(STAGES[1:])},
        "stage_p99_ms": {name: float(np.percentile(st[:, i], 99)) for i, name in enumerate(STAGES[1:])},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds-50ms", type=float, default=30.0)
    ap.add_argument("--seconds-1ms", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "runtime_bench")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from myocollab.force.registry import make_estimator
    from myocollab.sim.participant import Participant

    train = Participant(0).simulate_session(60.0, 0)
    test = Participant(0).simulate_session(20.0, 1)
    models = {"stream": None}
    fit_s = {}
    for name, hp in (("fos", {}), ("aga-tgnn", {"epochs": 3})):
        t = time.perf_counter()
        models[name] = make_estimator(name, **hp).fit(train)
        fit_s[name] = time.perf_counter() - t
    cases = []
    plan = [(kind, model, True) for kind, model in models.items()] + [("stream", None, False)]
    for kind, model, classify in plan:
        for cycle_s, seconds in ((0.05, args.seconds_50ms), (0.001, args.seconds_1ms)):
            res = run_case(test, kind, model, cycle_s, seconds, classify)
            cases.append(res)
            comp = res["compute_ms"]
            assert isinstance(comp, dict)
            print(f"{res['force']:>9} {cycle_s * 1e3:>4.0f} ms: p50 {comp['p50']:.3f} p99 {comp['p99']:.3f} max {comp['max']:.3f} ms, misses {res['deadline_misses']}/{res['cycles']}")
    load = os.getloadavg()
    out = {
        "command": ".venv/bin/python benchmarks/bench_runtime.py",
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch_threads": 1, "load_avg_end": load},
        "fit_s": fit_s,
        "target_p99_ms_at_1ms": 0.5,
        "cases": cases,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(out, indent=2))
    lines = [
        "# Runtime cycle latency",
        "",
        f"Command: `{out['command']}` (run {out['date_utc']}; {os.cpu_count()} CPUs shared with other jobs, "
        f"load average at the end {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f}; torch 1 thread).",
        "",
        "Compute latency = cycle start -> velocity command sent (inputs, force, Delta F, fuzzy, ADC, safety, robot).",
        "In-process sources (no LSL). Target at 1 ms cycles: p99 <= 0.5 ms.",
        "",
        "| force source | cycle | cycles | p50 ms | p99 ms | max ms | deadline misses | stage p50 ms: inputs / force / fuzzy / control / safety / send |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in cases:
        c = r["compute_ms"]
        s50, s99 = r["stage_p50_ms"], r["stage_p99_ms"]
        assert isinstance(c, dict) and isinstance(s50, dict) and isinstance(s99, dict)
        lines.append(
            f"| {r['force']} | {r['cycle_ms']:g} ms | {r['cycles']} | {c['p50']:.3f} | {c['p99']:.3f} | {c['max']:.3f} | "
            f"{r['deadline_misses']} | " + " / ".join(f"{s50[k]:.3f}" for k in ("inputs", "force", "classify", "control", "safety", "sent")) + " |"
        )
    lines.append("")
    args.out.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()

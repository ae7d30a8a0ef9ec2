"""Where a 50 ms cycle's compute goes, with pre-ingest: call counts per stage and a call-stack profile.

The loop of ``bench_runtime.py`` (AGA-TGNN, 3 training epochs; fuzzy classifier, ADC, safety,
kinematic robot; pre-ingest every 5 ms and 0.5 ms before the slot) run on the back-to-back clock
of ``bench_runtime.py`` (the sources see paced time, the cycles run without waiting), so the
numbers are the computation alone:

1. **Calls per cycle and stage**: every Python function call and every call into C (numpy,
   builtins) made inside ``OnlineLoop.step``, attributed to the stage between two of the cycle's
   clock reads (``sys.setprofile``), and the same inside one ``OnlineLoop.ingest`` call. The
   time a cycle costs after a sleep (cold caches) grows with the code and data it touches, so
   the call count is the measure to cut.
2. **A pyinstrument profile** of ``step`` and ``ingest`` over many cycles (sampling every 20 us).

Writes ``docs/results/profile_cycle50_<label>.txt``.

    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/profile_cycle_50ms.py --label before
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

from _common import profiled_loop, write_profile  # noqa: E402  (benchmarks/ is on sys.path when a script runs)

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


def build(cycle_s: float = 0.05):  # type: ignore[no-untyped-def]
    """The profiles' loop (``_common.profiled_loop``) on ``bench_runtime``'s back-to-back clock."""
    from bench_runtime import _BackToBackClock

    return profiled_loop(_BackToBackClock, cycle_s)


def count_calls(loop, cycles: int, ingest_s: float, lead_s: float) -> str:  # type: ignore[no-untyped-def]
    """Calls per cycle per stage of ``step`` and per ``ingest`` call (mean over ``cycles``)."""
    from myocollab.runtime.loop import STAGES

    clock = loop.clock
    state = {"where": None, "stage": 0}
    per_stage: list[Counter[str]] = [Counter() for _ in STAGES[1:]]
    per_ingest: Counter[str] = Counter()
    n_ingest = [0]
    now_code = type(clock).now.__code__
    step_code = type(loop).step.__code__

    def prof(frame, event, arg):  # type: ignore[no-untyped-def]
        where = state["where"]
        if where is None:
            return
        if event == "call":
            if frame.f_code is now_code and where == "step" and frame.f_back.f_code is step_code:
                state["stage"] += 1  # one of the cycle's own clock reads: the next stage begins
                return
            name = f"{frame.f_code.co_name} ({Path(frame.f_code.co_filename).name})"
        elif event == "c_call":
            name = f"{getattr(arg, '__qualname__', getattr(arg, '__name__', '?'))} [C]"
        else:
            return
        if where == "step":
            k = state["stage"] - 1
            if 0 <= k < len(per_stage):
                per_stage[k][name] += 1
        else:
            per_ingest[name] += 1

    step0, ingest0 = loop.step, loop.ingest

    def step(*a, **kw):  # type: ignore[no-untyped-def]
        state["where"], state["stage"] = "step", 0
        try:
            return step0(*a, **kw)
        finally:
            state["where"] = None

    def ingest():  # type: ignore[no-untyped-def]
        state["where"] = "ingest"
        n_ingest[0] += 1
        try:
            return ingest0()
        finally:
            state["where"] = None

    loop.step, loop.ingest = step, ingest
    sys.setprofile(prof)
    try:
        loop.run(n_cycles=cycles, ingest_s=ingest_s, ingest_lead_s=lead_s)
    finally:
        sys.setprofile(None)
        del loop.step, loop.ingest
    lines = [f"## Calls per cycle (mean of {cycles} cycles of 50 ms, pre-ingest {ingest_s * 1e3:g} ms / lead "
             f"{lead_s * 1e3:g} ms)", ""]
    total = 0.0
    for name, cnt in zip(STAGES[1:], per_stage, strict=True):
        n = sum(cnt.values()) / cycles
        total += n
        top = ", ".join(f"{k} {v / cycles:.1f}" for k, v in cnt.most_common(12))
        lines.append(f"- {name}: {n:.1f} calls: {top}")
    lines.append(f"- whole step (start -> sent): {total:.1f} calls")
    ni = max(n_ingest[0], 1)
    top = ", ".join(f"{k} {v / ni:.1f}" for k, v in per_ingest.most_common(15))
    lines.append(f"- one ingest call ({n_ingest[0] / cycles:.1f} per cycle): {sum(per_ingest.values()) / ni:.1f} calls: {top}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--label", default="")
    ap.add_argument("--cycles", type=int, default=500, help="Cycles profiled by pyinstrument.")
    args = ap.parse_args()
    from myocollab.runtime.config import RuntimeConfig

    cfg = RuntimeConfig()
    ingest_s, lead_s = cfg.pre_ingest_s, cfg.ingest_lead_s
    loop = build()
    loop.run(n_cycles=50, ingest_s=ingest_s, ingest_lead_s=lead_s)  # warm-up
    calls = count_calls(loop, 200, ingest_s, lead_s)

    def work() -> str:
        loop.run(n_cycles=args.cycles, ingest_s=ingest_s, ingest_lead_s=lead_s)
        return f"{args.cycles} cycles (pyinstrument, interval 20 us)"

    write_profile("cycle50", args.label, "50 ms cycle with pre-ingest: OnlineLoop, AGA-TGNN (3 epochs), fuzzy "
                  "classifier, ADC, safety, KinematicRobot; back-to-back clock", work, OUT, "profile_cycle_50ms.py",
                  head_chars=8000, interval_s=2e-5, preamble=calls)


if __name__ == "__main__":
    main()

"""Serial vs pooled evaluation of the comparison's trials, alternated in one run (issue 14).

Fits/trains GPRIL, ADC and the proposed controller once (``quick`` budget, participant 1,
true-force path, as ``bench_compare.py``), then evaluates each on the same ``--trials``
seeded trials with ``evaluate_controller(workers=1)`` and ``workers=2`` in alternation
(``--rounds`` times), so both see the same machine load. Reports the evaluation seconds of
every round and whether the pooled results equal the serial ones field by field.

Run: ``nice -n 5 .venv/bin/python benchmarks/bench_compare_workers.py [--trials 30] [--rounds 2]``.
Writes ``docs/results/bench_compare_workers.{json,md}``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


def main() -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--budget", default="quick")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from myocollab.experiments.assembly_compare import (
        BUDGETS,
        build_controllers,
        evaluate_controller,
        prepare_participant,
    )

    setup = prepare_participant(1)
    names = ["GPRIL", "ADC", "proposed"]
    ctrls, _ = build_controllers(setup, BUDGETS[args.budget], 0, None, names)
    load0 = os.getloadavg()
    rounds: list[dict[str, float]] = []
    same = True
    refs: dict[str, object] = {}
    for _ in range(args.rounds):
        row: dict[str, float] = {}
        for workers in (1, 2):
            total = 0.0
            for name in names:
                t0 = time.perf_counter()
                trial_res, tr = evaluate_controller(name, ctrls[name], setup.env_factory, setup.criteria, args.trials,
                                              workers=workers)
                total += time.perf_counter() - t0
                got = ([asdict(r) for r in trial_res], asdict(tr))
                if workers == 1:
                    refs[name] = got
                else:
                    same = same and got == refs[name]
            row[f"workers_{workers}_s"] = total
        rounds.append(row)
    load1 = os.getloadavg()
    res = {
        "command": "nice -n 5 .venv/bin/python benchmarks/bench_compare_workers.py " + " ".join(sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "loadavg_start": list(load0),
        "loadavg_end": list(load1),
        "controllers": names,
        "trials": args.trials,
        "budget": args.budget,
        "rounds": rounds,
        "pooled_equals_serial": same,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_compare_workers.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "# Comparison evaluation: one process vs a pool of two (issue 14)",
        "",
        f"Command: `{res['command']}` ({res['date_utc']}; 2 cores shared with other agents' jobs, load average "
        f"{load0[0]:.1f} at the start, {load1[0]:.1f} at the end). {', '.join(names)} ({args.budget} budget, "
        f"participant 1, true-force path), {args.trials} trials each, serial and pooled evaluation alternated.",
        "",
        "| round | 1 process (s) | 2 processes (s) | speed-up |",
        "| ---: | ---: | ---: | ---: |",
        *[f"| {i + 1} | {r['workers_1_s']:.1f} | {r['workers_2_s']:.1f} | {r['workers_1_s'] / r['workers_2_s']:.2f}x |"
          for i, r in enumerate(rounds)],
        "",
        f"Pooled results (every per-trial field and the trial-0 trace) equal the serial ones: {same}.",
        "",
    ]
    (OUT / "bench_compare_workers.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()

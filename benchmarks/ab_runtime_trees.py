"""Interleaved A/B of the 50 ms cycle between two source trees (e.g. a git worktree of a base commit).

Each row is one ``bench_runtime.run_case`` of the AGA-TGNN loop (SCHED_FIFO as given, pre-ingest
and the other settings the tree's ``RuntimeConfig`` defaults to) in a fresh process whose
``PYTHONPATH`` is the tree's ``src``, with the same saved force model; trees alternate row by row,
so both see the same load. ``--phase-ms P`` pins the EMG/angle sample grid against the slots
(samples due at ``slot + P`` ms mod 1 ms, set right after the loop's start-up collection):
``0.25`` puts one sample into every slot's last 0.5 ms (the slot's cycle then consumes it),
``0.75`` none. Without it the phase is whatever the start-up gives (it differs run to run and
decides whether the force stage of a slot consumes a sample: ~0.015 vs ~0.04 ms).

    git worktree add /tmp/wt_base <base-commit>
    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/ab_runtime_trees.py --model runs/x/aga-tgnn \\
        --trees base=/tmp/wt_base,new=. --reps 2 --seconds 12 --phase-ms 0.25,0.75 --out /tmp/ab.jsonl

``--model`` is a saved AGA-TGNN (``ForceEstimator.save``); without it one is trained (3 epochs,
``Participant(0)``, 60 s) and saved to ``<out>.model`` first. Prints one line per row and
appends the row's ``run_case`` dict (plus ``tree``, ``phase_ms``, ``load``) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path


def _row(args: argparse.Namespace) -> None:
    """One row in this process (the tree is the one on sys.path)."""
    import gc

    import torch

    torch.set_num_threads(1)
    sys.path.insert(0, str(Path(args.tree) / "benchmarks"))
    import bench_runtime as br

    from myocollab.force.base import ForceEstimator
    from myocollab.runtime import loop as loop_mod
    from myocollab.runtime.sources import ArraySource
    from myocollab.sim.participant import Participant

    test = Participant(0).simulate_session(20.0, 1)
    model = ForceEstimator.load(args.model)
    if args.phase_ms is not None:
        sources: list[ArraySource] = []
        init0, start0 = ArraySource.__init__, loop_mod.SlackCollector.start

        def init(self, *a, **kw):  # type: ignore[no-untyped-def]
            init0(self, *a, **kw)
            sources.append(self)

        def start(self) -> None:  # type: ignore[no-untyped-def]
            start0(self)  # the loop's t0 is read right after this (and the backlog discard)
            for src in sources:
                src.t0_s = self.clock.now() - args.phase_ms / 1e3

        ArraySource.__init__ = init  # type: ignore[method-assign]
        loop_mod.SlackCollector.start = start  # type: ignore[method-assign]
    gc.collect()
    r = br.run_case(test, "aga-tgnn", model, 0.05, args.seconds, rt_priority=args.realtime_priority,
                    rt_cpu=args.realtime_cpu)
    r.update(tree=args.label, phase_ms=args.phase_ms, load=os.getloadavg()[0])
    c = r["compute_ms"]
    stages = " / ".join(f"{v:.3f}" for v in r["stage_p50_ms"].values())
    print(f"{args.label}@{args.phase_ms}: p50 {c['p50']:.3f} p99 {c['p99']:.3f} max {c['max']:.3f} ms, misses "
          f"{r['deadline_misses']}/{r['cycles']}, steal {r['steal_ms']} ms, load {r['load']:.2f}, stage p50 {stages}",
          flush=True)
    with open(args.out, "a") as fh:
        fh.write(json.dumps(r) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trees", default="", help="label=path,label=path (source trees, each with src/ and benchmarks/)")
    ap.add_argument("--model", default="", help="saved AGA-TGNN directory (default: train one)")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--phase-ms", default="", help="comma-separated phases, ms (empty: not pinned)")
    ap.add_argument("--realtime-priority", type=int, default=50)
    ap.add_argument("--realtime-cpu", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("/tmp/ab_runtime.jsonl"))
    ap.add_argument("--row", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tree", default="", help=argparse.SUPPRESS)
    ap.add_argument("--label", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.row:
        args.phase_ms = float(args.phase_ms) if args.phase_ms not in ("", "None") else None
        _row(args)
        return
    trees = [t.split("=", 1) for t in args.trees.split(",") if t]
    if len(trees) < 1:
        ap.error("--trees needs label=path entries")
    model = args.model
    if not model:
        import torch

        from myocollab.force.registry import make_estimator
        from myocollab.sim.participant import Participant

        torch.set_num_threads(1)
        model = str(make_estimator("aga-tgnn", epochs=3).fit(Participant(0).simulate_session(60.0, 0))
                    .save(str(args.out) + ".model"))
    phases = [p for p in args.phase_ms.split(",") if p] or [""]
    for _ in range(args.reps):
        for phase in phases:
            for label, path in trees:
                root = Path(path).resolve()
                env = dict(os.environ, PYTHONPATH=str(root / "src"))
                done = subprocess.run([sys.executable, __file__, "--row", "--tree", str(root), "--label", label, "--model",
                                       model, "--seconds", str(args.seconds), "--phase-ms", phase, "--out", str(args.out),
                                       "--realtime-priority", str(args.realtime_priority), "--realtime-cpu",
                                       str(args.realtime_cpu)], env=env, stderr=subprocess.PIPE, text=True)
                if done.returncode:  # the row's log is noise when it works, the reason when it fails
                    sys.exit(f"row {label}@{phase or 'unpinned'} ({root}) failed with exit code {done.returncode}:\n"
                             + "\n".join(done.stderr.splitlines()[-20:]))


if __name__ == "__main__":
    main()

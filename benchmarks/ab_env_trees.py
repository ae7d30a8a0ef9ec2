"""Interleaved A/B of the environment's per-step overhead between two source trees.

Each row is one process whose ``PYTHONPATH`` is a tree's ``src``: ``bench_env.run_case`` of the
``true+expert_reward`` case (``CollabAssemblyEnv(force_path="true")`` with the default expert
reward, the HumanFollower inside the timed loop) with the physics-only reference
(``bench_env.PhysicsOnly.replay``, interleaved per trial), after one warm-up trial. The benchmark
definition (``run_case``, ``PhysicsOnly``) is this script's sibling ``bench_env.py`` for every
tree, so only the package code differs. Trees alternate row by row, so both see the same load.

    git worktree add /tmp/wt_base HEAD   # (or: git archive HEAD | tar -x -C /tmp/wt_base)
    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/ab_env_trees.py \\
        --trees base=/tmp/wt_base,new=. --reps 5 --trials 5 --out /tmp/ab_env.jsonl

Prints one line per row (CPU us per control step: env with the reward and the follower, physics
only, the difference, and the ratio physics/env, the ``bench_env`` ratio) and, at the end, the
medians per tree; appends each row as JSON to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _row(args: argparse.Namespace) -> dict[str, object]:
    """One row in this process (the tree's package is the one on PYTHONPATH)."""
    import gc

    import myocollab  # first: bench_env puts this checkout's src/ on sys.path, the package is bound already

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_env as be

    from myocollab.sim.assembly import AssemblyConfig
    from myocollab.sim.assembly.env import CollabAssemblyEnv

    src = str(Path(myocollab.__file__).resolve().parents[1])
    cfg = AssemblyConfig()
    env = CollabAssemblyEnv(force_path="true", config=cfg)
    be.run_case(env, 1)  # warm-up (kernels, caches)
    ref = be.PhysicsOnly(cfg)
    gc.collect()
    r = be.run_case(env, args.trials, ref.replay)
    phys = ref.result()
    assert phys is not None
    us_env, us_phys = 1e6 / r["steps_per_s"], 1e6 / phys["steps_per_s"]
    return {"tree": args.label, "src": src, "trials": args.trials, "steps": r["control_steps"], "us_env": us_env,
            "us_phys": us_phys, "us_overhead": us_env - us_phys, "ratio": us_phys / us_env,
            "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trees", default="", help="label=path,label=path (source trees, each with src/)")
    ap.add_argument("--reps", type=int, default=5, help="rows per tree")
    ap.add_argument("--trials", type=int, default=5, help="trials per row")
    ap.add_argument("--out", type=Path, default=Path("/tmp/ab_env.jsonl"))
    ap.add_argument("--row", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--label", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.row:
        print(json.dumps(_row(args)))
        return
    trees = [t.split("=", 1) for t in args.trees.split(",") if t]
    if not trees:
        ap.error("--trees needs label=path entries")
    rows: dict[str, list[dict[str, float]]] = {label: [] for label, _ in trees}
    for _ in range(args.reps):
        for label, path in trees:
            env = dict(os.environ, PYTHONPATH=str(Path(path).resolve() / "src"))
            done = subprocess.run([sys.executable, __file__, "--row", "--label", label, "--trials", str(args.trials)],
                                  env=env, capture_output=True, text=True)
            if done.returncode:
                sys.exit(f"row {label} ({path}) failed with exit code {done.returncode}:\n"
                         + "\n".join(done.stderr.splitlines()[-20:]))
            r = json.loads(done.stdout.strip().splitlines()[-1])
            rows[label].append(r)
            print(f"{label}: env {r['us_env']:.1f} us/step, physics only {r['us_phys']:.1f}, overhead "
                  f"{r['us_overhead']:.1f}, ratio {r['ratio']:.3f}, load {r['load']:.2f} ({r['src']})", flush=True)
            with open(args.out, "a") as fh:
                fh.write(json.dumps(r) + "\n")
    for label, rs in rows.items():
        med = {k: statistics.median(float(r[k]) for r in rs) for k in ("us_env", "us_phys", "us_overhead", "ratio")}
        print(f"median {label} ({len(rs)} rows): env {med['us_env']:.1f} us/step, physics only {med['us_phys']:.1f}, "
              f"overhead {med['us_overhead']:.1f}, ratio {med['ratio']:.3f}")


if __name__ == "__main__":
    main()

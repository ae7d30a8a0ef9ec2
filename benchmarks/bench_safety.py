"""Cost of the safety rule per call: the runtime's ``SafetyLayer.decide`` and ``sanitize_velocity``.

Writes ``docs/results/bench_safety.json`` and ``docs/results/bench_safety.md``.

Run: ``.venv/bin/python benchmarks/bench_safety.py [--baseline REV] [--repeat 9] [--number 20000]``

Each case is timed with ``timeit`` (``--repeat`` rounds of ``--number`` calls; min and median per
call are reported). With ``--baseline REV`` the same cases are also timed on the source tree of git
revision ``REV`` (exported with ``git archive`` into a temporary folder), alternating the two trees
round by round in separate processes, so both see the same machine load.

Cases: ``decide`` -- one ``SafetyLayer.decide`` with an in-range request, a 5 N estimate, no contact
and two fresh streams (the common cycle); ``decide_clamped`` -- the same with an over-speed request;
``sanitize`` -- ``myocollab.safety.sanitize_velocity`` of an in-range request; ``rule_command`` --
``SafetyRule.command`` into a buffer (current tree only); ``env_step`` -- one step of
``CollabAssemblyEnv`` on the true-force path with the human follower and no reward (300 steps per
round, episodes reset as they end), where the rule replaced ``sanitize_velocity`` and the inline
force checks.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, timeit
sys.path.insert(0, sys.argv[1])
import numpy as np
from myocollab.runtime.safety import SafetyLayer
from myocollab.safety import sanitize_velocity
number, repeat = int(sys.argv[2]), int(sys.argv[3])
layer = SafetyLayer()
ok = np.array([0.01, -0.005, 0.002]); fast = np.array([0.05, -0.03, 0.0])
f = np.array([3.0, 4.0, 0.0]); c = np.zeros(3); fresh = {"emg": True, "angles": True}
def decide(v):
    return lambda: layer.decide(v, fresh=fresh, force_n=f, contact_force_n=c, late_streak=0, operator_stop=False)
cases = {"decide": decide(ok), "decide_clamped": decide(fast), "sanitize": lambda: sanitize_velocity(ok)}
try:
    from myocollab.safety import SafetyRule
    rule, out = SafetyRule(), np.empty(3)
    cases["rule_command"] = lambda: rule.command(ok, out)
except ImportError:
    pass
res = {}
for name, fn in cases.items():
    fn()
    res[name] = [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeat)]
from myocollab.sim.assembly import AssemblyConfig, HumanFollower
from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward
env, ctl, steps = CollabAssemblyEnv(reward=NullReward(), config=AssemblyConfig()), HumanFollower(), 300
def run_env():
    k, seed = 0, 0
    while k < steps:
        obs, _ = env.reset(seed=seed); ctl.reset(); seed += 1; done = False
        while not done and k < steps:
            obs, _, te, tr, _ = env.step(ctl.act(obs[:3], obs[3:])); k += 1; done = te or tr
run_env()
res["env_step"] = [t / steps * 1e6 for t in timeit.repeat(run_env, number=1, repeat=max(3, repeat // 3))]
print(json.dumps(res))
"""


def _export(rev: str, dest: Path) -> Path:
    data = subprocess.run(["git", "-C", str(REPO), "archive", rev, "src"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")
    return dest / "src"


def _time(src: Path, number: int, repeat: int) -> dict[str, list[float]]:
    out = subprocess.run([sys.executable, "-c", CHILD, str(src), str(number), str(repeat)], check=True,
                         capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--baseline", default=None, help="git revision to compare with (e.g. HEAD~1)")
    ap.add_argument("--number", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds per tree")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = ap.parse_args()
    trees: dict[str, Path] = {"current": REPO / "src"}
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline:
            short = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", args.baseline], check=True,
                                   capture_output=True, text=True).stdout.strip()
            trees[f"baseline {short}"] = _export(args.baseline, Path(tmp))
        samples: dict[str, dict[str, list[float]]] = {k: {} for k in trees}
        load0 = os.getloadavg()[0]
        for _ in range(args.rounds):
            for label, src in trees.items():
                for case, ts in _time(src, args.number, args.repeat).items():
                    samples[label].setdefault(case, []).extend(ts)
        load1 = os.getloadavg()[0]
    summary = {
        label: {case: {"min_us": min(ts), "median_us": sorted(ts)[len(ts) // 2]} for case, ts in cases.items()}
        for label, cases in samples.items()
    }
    rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    doc = {
        "command": "python benchmarks/bench_safety.py" + (f" --baseline {args.baseline}" if args.baseline else ""),
        "commit_of_current_tree_parent": rev,
        "number": args.number, "repeat": args.repeat, "rounds": args.rounds,
        "load_average_1min": [load0, load1], "python": platform.python_version(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "results": summary,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_safety.json").write_text(json.dumps(doc, indent=2) + "\n")
    cases = sorted({c for s in summary.values() for c in s})
    lines = [
        "# bench_safety: the safety rule per call",
        "",
        f"`{doc['command']}` on {doc['date_utc']} UTC (working tree on top of {rev}), Python {doc['python']}, "
        f"load average {load0:.2f} -> {load1:.2f} (shared 2-core machine: absolute numbers are noisy, the "
        f"trees were timed alternately).",
        "",
        "| case | " + " | ".join(f"{label} min / median µs" for label in summary) + " |",
        "|---|" + "---|" * len(summary),
    ]
    for case in cases:
        cells = [f"{s[case]['min_us']:.2f} / {s[case]['median_us']:.2f}" if case in s else "—" for s in summary.values()]
        lines.append(f"| `{case}` | " + " | ".join(cells) + " |")
    (args.out / "bench_safety.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""Write ``docs/results/demo_full.md`` from finished demo runs (their ``summary.json`` and ``run.json``).

Run: ``.venv/bin/python benchmarks/demo_results.py RUN_DIR [RUN_DIR ...] [--out docs/results/demo_full.md]``,
e.g. the 2-worker and the 1-worker run of ``myocollab demo --out RUN_DIR --workers N``. The first run's
tables are printed; every run's wall time, worker count and load (``os.getloadavg`` before the cells,
after them) go into the timing table, and the ``summary.json`` files are compared byte for byte. A run
directory's ``run_cells.json``, when present, is read instead of its ``run.json``: a copy of the
``run.json`` of the invocation that ran the cells, kept before a later all-cached re-run (which
only rebuilds the report) overwrote it.
Nothing here runs the demo: the numbers are the runs' own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from myocollab.atomic import write_text_atomic  # noqa: E402


def _table_md(t: dict[str, Any]) -> list[str]:
    lines = [f"### {t['id']}. {t['title']}", "", "| " + " | ".join(map(str, t["columns"])) + " |",
             "|" + "---|" * len(t["columns"])]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in t["rows"]]
    if t.get("note"):
        lines += ["", str(t["note"])]
    return [*lines, ""]


def _run(r: Path) -> dict[str, Any]:
    f = r / "run_cells.json" if (r / "run_cells.json").is_file() else r / "run.json"
    return dict(json.loads(f.read_text()))


def render(runs: list[Path], header: str) -> str:
    first = json.loads((runs[0] / "summary.json").read_text())
    lines = ["# `myocollab demo`: a full run", "", header, ""]
    lines += ["| run | executor, workers | cells run / cached | sum of cell wall times (s) | sum of cell CPU times (s) "
              "| wall (s) | load before → after (1/5/15 min) |", "|---|---|---|---:|---:|---:|---|"]
    blobs = []
    for r in runs:
        run = _run(r)
        blobs.append((r / "summary.json").read_bytes())
        counts = run.get("counts", {})
        cell_sum = sum(float(v) for v in run.get("cell_seconds_by_kind", {}).values())
        cpu = run.get("cell_cpu_seconds_by_kind") or {}
        cpu_txt = f"{sum(float(v) for v in cpu.values()):.0f}" if cpu else "not recorded"
        lines.append(f"| `{r}` | {run.get('executor')}, {run.get('workers')} | {counts.get('done', 0)} / "
                     f"{counts.get('cached', 0)} | {cell_sum:.0f} | {cpu_txt} | **{float(run['wall_seconds']):.0f}** "
                     f"({float(run['wall_seconds']) / 60:.1f} min) | {run.get('load_before')} → "
                     f"{run.get('load_after')} |")
    lines.append("")
    if len(runs) > 1:
        same = all(b == blobs[0] for b in blobs[1:])
        lines += [f"`summary.json` (headline, configuration, every table) byte-identical across these runs: "
                  f"**{'yes' if same else 'NO'}**.", ""]
    run0 = _run(runs[0])
    lines += ["Cell time by kind in the first run (s, sum over its cells): " + ", ".join(
        f"{k} {v:.0f}" for k, v in sorted(run0.get("cell_seconds_by_kind", {}).items())) + ".", ""]
    slow = sorted(((cid, c["seconds"]) for cid, c in run0["cells"].items() if c.get("seconds")),
                  key=lambda x: -float(x[1]))[:8]
    lines += ["Slowest cells: " + ", ".join(f"`{cid}` {float(s):.0f} s" for cid, s in slow) + ".", ""]
    lines += ["Configuration: " + ", ".join(f"{k}={v}" for k, v in first["config"].items()), ""]
    for t in first["tables"]:
        lines += _table_md(t)
    lines += [f"Headline (from `{runs[0]}/summary.json`):", ""]
    lines += [f"- {k}: {v}" for k, v in first["headline"].items()]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "demo_full.md")
    ap.add_argument("--header", default="", help="Text under the title: the commands, commit and conditions.")
    a = ap.parse_args()
    write_text_atomic(a.out, render(a.runs, a.header))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

"""Mean-absolute-error tables (held-out session, task trials) and ranks from a force_compare.json.

Usage: ``.venv/bin/python benchmarks/issue12/summarise_cmp.py RUN_DIR``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

ORDER = ["aga-tgnn", "aga-tgnn-literal", "fixed-tgnn", "lstm-only", "fos", "lstm", "deep-lstm", "ridge"]


def table(models: dict[str, Any], get: Callable[[str], Any], title: str) -> None:
    print(f"\n{title}\n\n| model | seeds | x | y | z | mean of axes | rank |\n|---|---|---|---|---|---|---|")
    present = [m for m in ORDER if m in models]
    score = {m: float(np.mean([get(m)[a]["mean_error"]["mean"] for a in "xyz"])) for m in present}
    rank = {m: i + 1 for i, m in enumerate(sorted(score, key=score.__getitem__))}
    for m in present:
        s = get(m)
        cells = [f"{s[a]['mean_error']['mean']:.2f} ± {s[a]['mean_error']['std']:.2f}" for a in "xyz"]
        print(f"| {models[m]['display_name']} | {len(models[m]['seeds'])} | " + " | ".join(cells)
              + f" | {score[m]:.2f} | {rank[m]} |")


def main() -> None:
    with open(sys.argv[1] + "/force_compare.json") as fh:
        d = json.load(fh)
    models = d["models"]

    def held(m: str) -> Any:
        return models[m]["summary"]

    def task(m: str) -> Any:
        return models[m]["sets"]["task"]["summary"]

    table(models, held, "Held-out session: mean absolute error, N, mean ± std over seeds")
    if "task" in d.get("sets", {}):
        table(models, task, "Task trials (warm-up excluded): mean absolute error, N, mean ± std over seeds")
    for label, get in (("held-out", held), ("task", task)):
        if "aga-tgnn" in models and "ridge" in models and (label == "held-out" or "task" in d.get("sets", {})):
            a, r = get("aga-tgnn"), get("ridge")
            below = [round(100 * (1 - a[x]["mean_error"]["mean"] / r[x]["mean_error"]["mean"]), 1) for x in "xyz"]
            print(label, "AGA-TGNN below ridge, % per axis:", below)


if __name__ == "__main__":
    main()

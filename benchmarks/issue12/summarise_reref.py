"""Held-out-session tables with and without the session re-reference, from one force_compare.json.

Usage: ``.venv/bin/python benchmarks/issue12/summarise_reref.py RUN_DIR [RUN_DIR ...]`` (``force compare
--rereference-s S`` runs with the same S and data; their models are pooled into one table): mean absolute error per axis (mean ± std over seeds) of every model on
the held-out session after its first S s, without re-referencing (set ``noreref``) and with it
(the main tables), AGA-TGNN's distance to ridge per axis, and the estimated gains.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np
from summarise_cmp import ORDER  # noqa: E402  (same folder; run as a script)
from summarise_cmp import table as _table  # noqa: E402


def table(models: dict[str, Any], get: Callable[[str], Any], title: str) -> None:
    """``summarise_cmp.table``, then AGA-TGNN's distance to ridge per axis."""
    _table(models, get, title)
    if "aga-tgnn" in models and "ridge" in models:
        a, r = get("aga-tgnn"), get("ridge")
        below = [round(100 * (1 - a[x]["mean_error"]["mean"] / r[x]["mean_error"]["mean"]), 1) for x in "xyz"]
        print("\nAGA-TGNN below ridge, % per axis (target >= 15):", below)


def combined(models: dict[str, Any]) -> None:
    """One Markdown table: without | with re-reference per axis, and AGA-TGNN vs ridge."""
    print("\n| model | seeds | without: x | y | z | mean | **re-referenced**: x | y | z | mean |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for m in [m for m in ORDER if m in models]:
        cells = []
        for summ in (models[m]["sets"]["noreref"]["summary"], models[m]["summary"]):
            vals = [summ[a]["mean_error"] for a in "xyz"]
            cells += [f"{v['mean']:.2f} ± {v['std']:.2f}" for v in vals] + [f"{np.mean([v['mean'] for v in vals]):.2f}"]
        print(f"| {models[m]['display_name']} | {len(models[m]['seeds'])} | " + " | ".join(cells) + " |")


def main() -> None:
    models: dict[str, Any] = {}
    rr: dict[str, Any] = {}
    for run in sys.argv[1:]:
        with open(run + "/force_compare.json") as fh:
            d = json.load(fh)
        models.update(d["models"])
        rr.setdefault("reference_s", d["rereference"]["reference_s"])
        if d["rereference"]["reference_s"] != rr["reference_s"]:
            raise SystemExit(f"{run}: another reference_s")
        rr.setdefault("gains", {}).update(d["rereference"]["gains"])
    s = rr.get("reference_s", 0.0)
    table(models, lambda m: models[m]["sets"]["noreref"]["summary"],
          f"Held-out session after its first {s:g} s, WITHOUT re-reference: MAE, N")
    table(models, lambda m: models[m]["summary"], f"Held-out session after its first {s:g} s, re-referenced: MAE, N")
    gains = rr.get("gains", {})
    if gains:
        first = next(iter(gains.values()))[0]
        same = all(np.allclose(g, first, rtol=0, atol=0) for v in gains.values() for g in v)
        print("\nestimated gains (session 2 / calibration):", [round(g, 3) for g in first],
              "- identical for every model and seed:", same)
    combined(models)


if __name__ == "__main__":
    main()

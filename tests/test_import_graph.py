"""The import graph runs with the data flow (issue 13 target): ``data -> signals -> force -> skill ->
control -> runtime``; ``sim`` is the world (never imports force, control or runtime); the core
(``config``, ``rig``, ``interfaces``, ``safety``, ``atomic``, ``jit``) imports only the core; only the
edge (``experiments``, ``report``, ``cli``, ``sweep``) imports the edge. Every ``import`` counts,
including the lazy ones inside functions."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import myocollab

ROOT = Path(myocollab.__file__).resolve().parent
CORE = {"config", "rig", "interfaces", "safety", "atomic", "jit", "__init__"}
STAGES = ("data", "signals", "force", "skill", "control", "runtime")
EDGE = {"experiments", "report", "cli", "sweep", "__main__"}


def _edges() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = defaultdict(set)
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT)
        pkg = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for m in names:
                parts = m.split(".")
                if parts[0] == "myocollab" and len(parts) > 1 and parts[1] != pkg:
                    edges[pkg].add(parts[1])
    return edges


def _allowed(src: str) -> set[str]:
    if src in CORE:
        return CORE
    if src == "sim":
        return CORE | {"data", "signals", "skill"}
    if src in STAGES:
        return CORE | set(STAGES[: STAGES.index(src)]) | {"sim"}
    assert src in EDGE, f"package {src!r} is in no layer of the import-graph test; add it"
    return CORE | set(STAGES) | {"sim"} | EDGE


def test_no_import_runs_against_the_data_flow() -> None:
    edges = _edges()
    bad = sorted(f"{src} -> {dst}" for src, dsts in edges.items() for dst in dsts if dst not in _allowed(src))
    assert not bad, f"imports against the data flow: {bad}"


def test_the_rig_sits_at_the_bottom() -> None:
    assert _edges()["rig"] <= {"config"}
    assert {"data", "force", "skill", "control", "runtime", "sim"} <= {p for p, d in _edges().items() if "rig" in d}

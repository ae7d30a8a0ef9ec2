"""Cached, resumable pipeline stages.

A stage is a named function that writes its outputs into ``out_dir/<name>/`` and returns a
JSON-serialisable *manifest*: the tables and figures it made (for the report) and any values
later stages need. The runner stores the manifest with a cache key (a hash of the stage's own
configuration and of the keys of the stages it depends on) in ``stage.json``. A re-run with
the same configuration reuses a finished stage; ``force=True`` redoes it; an interrupted run
resumes from the last finished stage because unfinished stages never write ``stage.json``.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from myocollab.atomic import write_json_atomic

__all__ = ["MANIFEST_VERSION", "Stage", "StageResult", "run_stages", "write_json_atomic"]

#: Version of the manifest layout; bump when it changes so stale caches are redone.
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Stage:
    """One step of a pipeline.

    Attributes
    ----------
    name : str
        Folder name under the run directory and key in the run summary.
    title : str
        Human-readable title (progress bars, report).
    run : callable
        ``run(stage_dir: Path, config: dict, upstream: dict[str, dict]) -> dict`` returning the
        manifest. ``upstream`` maps each dependency's name to its manifest.
    config : mapping
        JSON-serialisable configuration of this stage (part of the cache key).
    depends : sequence of str
        Names of earlier stages whose manifests this stage reads.
    """

    name: str
    title: str
    run: Callable[[Path, dict[str, Any], dict[str, dict[str, Any]]], dict[str, Any]]
    config: Mapping[str, Any] = field(default_factory=dict)
    depends: Sequence[str] = ()


@dataclass
class StageResult:
    """Outcome of one stage in a run: its manifest, run time and whether the cache served it."""

    name: str
    title: str
    manifest: dict[str, Any]
    seconds: float
    cached: bool
    key: str


def _stable_hash(obj: Any) -> str:
    blob = json.dumps(obj, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def run_stages(
    stages: Sequence[Stage],
    run_dir: Path,
    *,
    force: bool = False,
    on_start: Callable[[Stage, bool], None] | None = None,
    on_done: Callable[[StageResult], None] | None = None,
) -> list[StageResult]:
    """Run ``stages`` in order with caching.

    Parameters
    ----------
    stages : sequence of Stage
        In dependency order (a stage may only depend on earlier ones).
    run_dir : Path
        Run directory; stage ``s`` writes into ``run_dir / s.name``.
    force : bool
        Redo every stage even when a matching cache exists.
    on_start, on_done : callable, optional
        Progress hooks: ``on_start(stage, cached)`` before, ``on_done(result)`` after each stage.

    Returns
    -------
    list of StageResult
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    keys: dict[str, str] = {}
    manifests: dict[str, dict[str, Any]] = {}
    results: list[StageResult] = []
    for stage in stages:
        missing = [d for d in stage.depends if d not in manifests]
        if missing:
            raise ValueError(f"stage {stage.name!r} depends on {missing}, which do not run before it")
        key = _stable_hash(
            {"v": MANIFEST_VERSION, "name": stage.name, "config": dict(stage.config),
             "upstream": {d: keys[d] for d in stage.depends}}
        )
        stage_dir = run_dir / stage.name
        marker = stage_dir / "stage.json"
        cached_entry: dict[str, Any] | None = None
        if not force and marker.is_file():
            try:
                entry = json.loads(marker.read_text())
                if entry.get("key") == key:
                    cached_entry = entry
            except (OSError, json.JSONDecodeError):
                cached_entry = None
        if on_start is not None:
            on_start(stage, cached_entry is not None)
        if cached_entry is not None:
            result = StageResult(stage.name, stage.title, cached_entry["manifest"],
                                 float(cached_entry["seconds"]), True, key)
        else:
            if marker.exists():
                marker.unlink()
            stage_dir.mkdir(parents=True, exist_ok=True)
            t0 = time.perf_counter()
            manifest = stage.run(stage_dir, dict(stage.config), {d: manifests[d] for d in stage.depends})
            seconds = time.perf_counter() - t0
            write_json_atomic(marker, {"key": key, "seconds": seconds, "manifest": manifest,
                                       "config": dict(stage.config), "title": stage.title})
            result = StageResult(stage.name, stage.title, manifest, seconds, False, key)
        keys[stage.name] = key
        manifests[stage.name] = result.manifest
        results.append(result)
        if on_done is not None:
            on_done(result)
    return results

"""The cells of a sweep: what each computes, its cache key, and the graph they form.

Four kinds, each a pure function of its configuration and its upstream cells' outputs:

=============  =================================================================================
``recordings``  one per participant: the calibration session (session 1, the participant's
                protocol) and the held-out test session (session 2), simulated; the calibration's
                posture coverage of the task (:func:`myocollab.data.coverage.posture_coverage`).
``force``       one per participant x seed x force model (deterministic models: one per
                participant): calibrate on the calibration session and evaluate on the test
                session through :func:`myocollab.experiments.force_compare.run_force_compare`
                (the Table 3 protocol), keep the model and its test-session predictions.
``skill``       leader-follower demonstrations (``simulate_demos``) and their skill criteria
                (``extract_skill`` at the control cycle), computed once; the demo's controller
                cells take both from it, so the criteria the report shows are the ones the
                controllers are rewarded with.
``controller``  one per participant x seed x controller x force path: build (fit or train)
                through :func:`myocollab.control.registry.build_controller` in the participant's
                world (:func:`myocollab.experiments.assembly_compare.prepare_participant`; with a
                ``skill`` upstream, its demonstrations and criteria) and evaluate on the seeded
                trials (:func:`myocollab.control.evaluation.evaluate_controller`), keeping the
                first trial's trace (Figure 13); on the estimated path the participant's
                calibrated force model (a ``force`` cell) is in the loop.
=============  =================================================================================

A cell's key is a hash of its kind, its configuration and its upstream cells' keys (which are
themselves hashes of everything upstream), so a key names a result completely. A cell's output
is a JSON ``result`` (deterministic: it depends only on the cell's configuration and seed, never
on the executor, worker count or completion order; wall times go to ``timing``) and ``files``
(bytes by relative path: recordings, the trained model, checkpoints), so a worker needs no shared
file system: the driver writes outputs into the cache.

Every cell runs with one torch thread (intra- and inter-op) and one BLAS/OpenMP thread, and seeds Python's, NumPy's legacy
and torch's global generators from its key at its start: the library takes generators
explicitly, and any third-party code that reaches for a global one gets the same stream
whichever worker runs the cell, after whatever ran before.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import tempfile
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from myocollab.rig import Rig
from myocollab.sweep.config import CALIBRATION_SESSION, TEST_SESSION, ParticipantSpec, SweepSpec

__all__ = ["CELL_VERSION", "FAULTS_ENV", "Cell", "CellGraph", "CellOutput", "execute_cell", "expand_cells"]

#: Bump when a cell's computation or output layout changes: every cached cell is then redone.
CELL_VERSION = 3
#: Test hook: a folder where a file ``<cell id with / as __>.exit`` makes that cell's worker die
#: (``os._exit``) and ``.raise`` makes it raise, once each (the file is consumed). Used by the tests
#: to simulate a lost worker and a failing cell; unset in normal use.
FAULTS_ENV = "MYOCOLLAB_SWEEP_FAULTS"


@dataclass(frozen=True)
class Cell:
    """One independent unit of a sweep.

    Attributes
    ----------
    id : str
        Human-readable, unique in the sweep (``force/p1/lstm/s0``).
    kind : str
        ``recordings``, ``force`` or ``controller``.
    config : dict
        JSON-ready configuration (part of the key).
    upstream : tuple of (role, cell id)
        Cells whose outputs this one reads.
    key : str
        Hash of kind, config and the upstream keys (filled by :func:`expand_cells`).
    cpus, memory_mb : float, int
        Resource request (Ray: per task; local: one pool slot per cell).
    max_retries : int
        Re-runs after a lost worker.
    priority : float
        Among cells ready at the same time, higher runs first (e.g. the expected run time, so the
        longest cells start early and the pool is not left with one long cell at the end). Not
        part of the key: it changes when a cell runs, never what it computes.
    """

    id: str
    kind: str
    config: dict[str, Any]
    upstream: tuple[tuple[str, str], ...] = ()
    key: str = ""
    cpus: float = 1.0
    memory_mb: int = 1500
    max_retries: int = 2
    priority: float = 0.0

    @property
    def safe_id(self) -> str:
        """The id as a file name."""
        return self.id.replace("/", "__")


@dataclass
class CellOutput:
    """What a cell returns: a deterministic JSON ``result``, wall ``timing`` and ``files`` (bytes)."""

    result: dict[str, Any]
    timing: dict[str, Any] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)


def cell_key(kind: str, config: Mapping[str, Any], upstream_keys: Mapping[str, str]) -> str:
    """The cache key: 20 hex digits of a SHA-256 over kind, config, upstream keys and versions."""
    from myocollab import __version__

    blob = json.dumps({"v": CELL_VERSION, "myocollab": __version__, "kind": kind, "config": dict(config),
                       "upstream": dict(upstream_keys)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


class CellGraph:
    """Cells added upstream before downstream, each keyed as it is added.

    ``cpus``, ``memory_mb`` and ``max_retries`` are the resources every cell asks for.
    """

    def __init__(self, cpus: float = 1.0, memory_mb: int = 1500, max_retries: int = 2) -> None:
        self.cells: list[Cell] = []
        self.keys: dict[str, str] = {}
        self._res = (float(cpus), int(memory_mb), int(max_retries))

    def add(self, cid: str, kind: str, config: dict[str, Any], upstream: tuple[tuple[str, str], ...] = (),
            priority: float = 0.0) -> str:
        """Add a cell (its upstream cells must be in the graph already); returns its id."""
        if cid in self.keys:
            raise ValueError(f"cell {cid!r} added twice")
        missing = [uid for _, uid in upstream if uid not in self.keys]
        if missing:
            raise ValueError(f"cell {cid!r}: upstream {missing} not in the graph (add upstream cells first)")
        key = cell_key(kind, config, {role: self.keys[uid] for role, uid in upstream})
        self.keys[cid] = key
        cpus, mem, retries = self._res
        self.cells.append(Cell(cid, kind, config, upstream, key, cpus, mem, retries, priority))
        return cid


def expand_cells(spec: SweepSpec) -> list[Cell]:
    """All cells of ``spec``, upstream before downstream, keys filled in."""
    from myocollab.experiments.force_compare import DETERMINISTIC

    res = spec.resources
    graph = CellGraph(res.cpus_per_cell, res.memory_mb_per_cell, res.max_retries)
    add = graph.add

    for p in spec.participants:
        rec_id = f"rec/{p.label}"
        add(rec_id, "recordings", {"participant": p.to_dict(), "calibration_s": spec.sessions.calibration_s,
                                   "test_s": spec.sessions.test_s, "calibration_session": CALIBRATION_SESSION,
                                   "test_session": TEST_SESSION})
        if spec.force is not None:
            for model in spec.force.models:
                seeds: list[int | None] = [None] if model in DETERMINISTIC else list(spec.seeds)
                for seed in seeds:
                    cid = f"force/{p.label}/{model}" + ("" if seed is None else f"/s{seed}")
                    add(cid, "force", {"participant": p.to_dict(), "model": model, "seed": seed,
                                       "epochs": None if model in DETERMINISTIC else spec.force.epochs,
                                       "hyperparameters": spec.force.hp(model)}, (("recordings", rec_id),))
        if spec.control is not None:
            c = spec.control
            for seed in spec.seeds:
                for path in c.force_paths:
                    for name in c.controllers:
                        config = {"participant": p.to_dict(), "controller": name, "seed": seed, "force_path": path,
                                  "budget": c.budget, "trials": c.trials}
                        upstream: tuple[tuple[str, str], ...] = ()
                        if path == "estimated":
                            assert spec.force is not None
                            fm = c.force_model
                            fid = f"force/{p.label}/{fm}" + ("" if fm in DETERMINISTIC else f"/s{seed}")
                            config["force_model"] = fm
                            upstream = (("force_model", fid),)
                        add(f"ctrl/{p.label}/{name}/{path}/s{seed}", "controller", config, upstream)
    return graph.cells


# ---------------------------------------------------------------------------- execution
def _participant(config: Mapping[str, Any]) -> ParticipantSpec:
    d = config["participant"]
    return ParticipantSpec(int(d["seed"]), str(d["arm"]), str(d["protocol"]))


def _read_dir(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _upstream_dir(up: CellOutput | str, scratch: Path, role: str) -> Path:
    """A folder holding ``up``'s files: the committed cache folder itself, or a copy of in-memory bytes."""
    if isinstance(up, str):
        return Path(up) / "files"
    root = scratch / f"upstream_{role}"
    for rel, data in up.files.items():
        target = root / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    return root


def _json_ready(obj: Any) -> Any:
    """Plain JSON types (numpy scalars and arrays unwrapped, non-finite floats as None, tuples as lists)."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return _json_ready(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    return str(obj)


def _split_timing(obj: Any, timing: dict[str, Any], path: str = "") -> Any:
    """``obj`` without wall times (keys ending in ``seconds`` or starting with ``wall``, e.g. the
    training curves' ``wall_s``); those go to ``timing`` by dotted path."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            where = f"{path}.{k}" if path else str(k)
            if str(k).endswith("seconds") or str(k).startswith("wall"):
                timing[where] = v
            else:
                out[k] = _split_timing(v, timing, where)
        return out
    if isinstance(obj, list):
        return [_split_timing(v, timing, f"{path}[{i}]") for i, v in enumerate(obj)]
    return obj


def _cell_rig(cfg: Mapping[str, Any], p: ParticipantSpec | None = None) -> Rig:
    """The run's rig of a cell: ``cfg["rig"]`` (a :meth:`Rig.to_dict`; absent: the built-in rig)
    with the cell's participant ``p`` (seed and arm) when given."""
    rig = Rig.from_dict(dict(cfg["rig"])) if cfg.get("rig") is not None else Rig()
    return rig if p is None else rig.with_participant(seed=p.seed, arm=p.arm)


def _run_recordings(cell: Cell, scratch: Path, upstream: Mapping[str, CellOutput | str]) -> tuple[dict[str, Any], dict[str, Any]]:
    from myocollab.data.coverage import posture_coverage
    from myocollab.data.io import write_recording
    from myocollab.experiments.calibration import MAX_OUTSIDE
    from myocollab.sim.participant import Participant

    cfg = cell.config
    p = _participant(cfg)
    person = Participant(p.seed, arm=p.arm)
    t0 = time.perf_counter()
    rig = _cell_rig(cfg, p)
    calib = person.simulate_session(float(cfg["calibration_s"]), int(cfg["calibration_session"]), protocol=p.protocol,
                                    rig=rig)
    test = person.simulate_session(float(cfg["test_s"]), int(cfg["test_session"]), protocol=p.protocol, rig=rig)
    sim_s = time.perf_counter() - t0
    out = scratch / "out"
    write_recording(calib, out / "calibration.npz")
    write_recording(test, out / "test.npz")
    task, names = person.task_postures()
    assert calib.angles is not None
    cov = posture_coverage(calib.angles, task, names)
    result = {"participant": p.to_dict(), "calibration_s": calib.duration_s, "test_s": test.duration_s,
              "coverage": cov.to_dict(), "coverage_warning": cov.warning(MAX_OUTSIDE)}
    return result, {"simulate_seconds": sim_s}


def _run_force(cell: Cell, scratch: Path, upstream: Mapping[str, CellOutput | str]) -> tuple[dict[str, Any], dict[str, Any]]:
    from myocollab.data.io import read_recording
    from myocollab.experiments.force_compare import run_force_compare

    cfg = cell.config
    rec_dir = _upstream_dir(upstream["recordings"], scratch, "recordings")
    train, test = read_recording(rec_dir / "calibration.npz"), read_recording(rec_dir / "test.npz")
    model = str(cfg["model"])
    seed = 0 if cfg["seed"] is None else int(cfg["seed"])
    hp = dict(cfg["hyperparameters"])
    work = scratch / "compare"
    summary = run_force_compare(train, test, work, seeds=[seed], models=[model], epochs=cfg["epochs"],
                                hyperparameters={model: hp} if hp else None, figures=False, progress=False,
                                label=cell.id)
    entry = summary["models"][model]
    timing: dict[str, Any] = {"train_seconds": list(entry["train_seconds"])}
    fit_info = _split_timing(_json_ready(entry["fit_info"][0]), timing, "fit_info")
    result = {"participant": cfg["participant"], "model": model, "display_name": entry["display_name"],
              "seed": cfg["seed"], "metrics": _json_ready(entry["per_seed"][0]), "fit_info": fit_info,
              "hyperparameters": _json_ready(entry["hyperparameters"])}
    out = scratch / "out"
    model_dir = work / "models" / model
    for rel, data in _read_dir(model_dir).items():
        target = out / "model" / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    # The test-session predictions (t, force_pred, force_true): Figures 9-11 are drawn from them.
    (out / "predictions.npz").write_bytes((work / f"predictions_{model}.npz").read_bytes())
    return result, timing


def _run_skill(cell: Cell, scratch: Path, upstream: Mapping[str, CellOutput | str]) -> tuple[dict[str, Any], dict[str, Any]]:
    from myocollab.data.demos import write_demos
    from myocollab.sim.assembly.config import AssemblyConfig
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    cfg = cell.config
    rig = _cell_rig(cfg)
    acfg = AssemblyConfig.from_rig(rig)
    t0 = time.perf_counter()
    demos = simulate_demos(int(cfg["n_demos"]), seed=int(cfg["demo_seed"]), config=acfg)
    criteria = extract_skill(demos, rig=rig)
    write_demos(demos, scratch / "out" / "demos.h5")
    result = {"n_demos": len(demos), "demo_seed": int(cfg["demo_seed"]),
              "successes": sum(bool(d.meta.get("success")) for d in demos), "criteria": criteria.to_dict()}
    return result, {"simulate_seconds": time.perf_counter() - t0}


def _skill_inputs(up: CellOutput | str, scratch: Path) -> tuple[Any, Any]:
    """The demonstrations and the criteria of a ``skill`` cell."""
    from myocollab.data.demos import read_demos
    from myocollab.skill.criteria import SkillCriteria

    folder = _upstream_dir(up, scratch, "skill")
    result = up.result if isinstance(up, CellOutput) else json.loads((Path(up) / "cell.json").read_text())["result"]
    return read_demos(folder / "demos.h5"), SkillCriteria.from_dict(result["criteria"])


def _run_controller(cell: Cell, scratch: Path, upstream: Mapping[str, CellOutput | str]) -> tuple[dict[str, Any], dict[str, Any]]:
    from myocollab.control.evaluation import evaluate_controller, summarise
    from myocollab.control.registry import BUDGETS, BuildContext, build_controller
    from myocollab.experiments.assembly_compare import prepare_participant

    cfg = cell.config
    p = _participant(cfg)
    factory = None
    if cfg["force_path"] == "estimated":
        from myocollab.force.streaming import streaming_factory

        factory = streaming_factory(_upstream_dir(upstream["force_model"], scratch, "force_model") / "model")
    if "skill" in upstream:
        demos, criteria = _skill_inputs(upstream["skill"], scratch)
        setup = prepare_participant(p.seed, force_source_factory=factory, arm=p.arm, demos=demos, criteria=criteria,
                                    rig=_cell_rig(cfg, p))
    else:
        setup = prepare_participant(p.seed, force_source_factory=factory, arm=p.arm, rig=_cell_rig(cfg, p))
    name = str(cfg["controller"])
    out = scratch / "out"
    ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS[str(cfg["budget"])], int(cfg["seed"]), out, None,
                       setup.reward)
    t0 = time.perf_counter()
    ctl, info = build_controller(name, ctx)
    t1 = time.perf_counter()
    trials, trace = evaluate_controller(name, ctl, setup.env_factory, setup.criteria, int(cfg["trials"]))
    timing: dict[str, Any] = {"build_seconds": t1 - t0, "eval_seconds": time.perf_counter() - t1}
    # The first trial's operator force and robot speed (Figure 13).
    (out / "trace.json").write_text(json.dumps(_json_ready(asdict(trace)), separators=(",", ":")))
    result = {"participant": cfg["participant"], "controller": name, "seed": cfg["seed"],
              "force_path": cfg["force_path"], "force_path_label": setup.force_path_label,
              "summary": _json_ready(summarise(trials)),
              "trials": _split_timing(_json_ready([asdict(r) for r in trials]), timing, "trials"),
              "training": _split_timing(_json_ready(info), timing, "training")}
    return result, timing


_KINDS = {"recordings": _run_recordings, "force": _run_force, "skill": _run_skill, "controller": _run_controller}


def _inject_fault(cell: Cell) -> None:
    folder = os.environ.get(FAULTS_ENV)
    if not folder:
        return
    for suffix in ("exit", "raise"):
        marker = Path(folder) / f"{cell.safe_id}.{suffix}"
        try:
            marker.unlink()  # whoever removes the marker owns the fault: it fires once
        except FileNotFoundError:
            continue
        if suffix == "exit":
            os._exit(3)
        raise RuntimeError(f"injected fault in {cell.id}")


def _fix_process_state(cell: Cell) -> None:
    """One torch thread; global generators seeded from the cell's key (see the module docstring)."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set in this process (it can be set only once)
        pass
    seed = int(cell.key[:8], 16) if cell.key else 0
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - a cell is an entry point: any stray global use repeats per cell
    torch.manual_seed(seed)


def execute_cell(cell: Cell, upstream: Mapping[str, CellOutput | str]) -> CellOutput:
    """Run ``cell`` in this process.

    Parameters
    ----------
    cell : Cell
    upstream : mapping role -> CellOutput or str
        Each upstream cell's output, in memory (Ray) or as the path of its committed cache folder
        (local executor).

    Returns
    -------
    CellOutput
        ``files`` holds everything the cell wrote under its output folder.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    _fix_process_state(cell)
    _inject_fault(cell)
    if cell.kind not in _KINDS:
        raise ValueError(f"unknown cell kind {cell.kind!r}")
    from threadpoolctl import threadpool_limits

    t0, c0 = time.perf_counter(), time.process_time()
    # BLAS/OpenMP pools at one thread too: a pool sized at import (2 threads in a forked worker, 1 in
    # a Ray worker) would change the summation order of e.g. FOS's least squares in the last bits.
    with threadpool_limits(limits=1), tempfile.TemporaryDirectory(prefix="myocollab-cell-") as tmp:
        scratch = Path(tmp)
        (scratch / "out").mkdir()
        result, timing = _KINDS[cell.kind](cell, scratch, upstream)
        files = _read_dir(scratch / "out")
    # cpu_seconds: this process's CPU time in the cell, which a shared machine's load does not inflate
    timing = _json_ready({**timing, "cell_seconds": time.perf_counter() - t0,
                          "cpu_seconds": time.process_time() - c0, "pid": os.getpid(),
                          "host": os.uname().nodename})
    return CellOutput(_json_ready(result), timing, files)

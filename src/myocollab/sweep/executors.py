"""Executors: where cells run. One interface, two engines.

* :class:`LocalExecutor` — a process pool on this machine (``forkserver``, else ``spawn``; ``workers`` processes,
  default the cores available to this process). A worker that dies (killed, out of memory)
  breaks the pool: the pool is rebuilt and the cells that were in flight are submitted again,
  up to each cell's ``max_retries``.
* :class:`RayExecutor` — Ray tasks, on a local Ray instance bound to 127.0.0.1 (no address) or an
  existing cluster (``auto`` or ``HOST:PORT``). Each task declares the cell's CPUs and memory,
  is retried by Ray when its worker is lost (``max_retries``; an exception raised by the cell is
  not retried), and receives its upstream cells' outputs as object references, so workers on
  other nodes need no shared file system. Ray is the optional extra ``myocollab[ray]``.

The driver (:func:`myocollab.sweep.runner.run_sweep`) submits a cell when its upstream cells are
finished and commits each completed output into the cache. Nothing an executor does changes a
cell's result: a cell runs the same function on the same inputs in any worker.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import traceback
from collections.abc import Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

from myocollab.sweep.cells import Cell, CellOutput, execute_cell

__all__ = ["EXECUTORS", "Completion", "Executor", "ExecutorError", "LocalExecutor", "RayExecutor",
           "available_cores", "make_executor"]

RAY_HINT = ("the Ray executor needs Ray: pip install 'myocollab[ray]' (in this checkout: "
            ".venv/bin/pip install -c constraints.txt -e '.[ray]')")


class ExecutorError(RuntimeError):
    """An executor that cannot start (Ray missing, an unreachable address); names what failed."""


@dataclass
class Completion:
    """A finished cell: its output, or the error (``lost``: the worker died and retries ran out)."""

    cell_id: str
    output: CellOutput | None = None
    error: str | None = None
    lost: bool = False


@dataclass(frozen=True)
class Upstream:
    """An upstream cell's output as the driver knows it: its key and committed cache folder."""

    key: str
    path: str


class Executor(Protocol):
    """What the driver needs of an engine."""

    name: str
    workers: int

    def start(self) -> None: ...

    def submit(self, cell: Cell, upstream: Mapping[str, Upstream]) -> None: ...

    def poll(self, timeout_s: float) -> list[Completion]: ...

    def slots(self, cpus_per_cell: float) -> int: ...

    def retries(self) -> dict[str, int]: ...

    def shutdown(self) -> None: ...

    def describe(self) -> dict[str, Any]: ...


def available_cores() -> int:
    """Cores this process may use (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------------------- local
#: Imported once by the forkserver, so that workers start without importing them again.
_PRELOAD: tuple[str, ...] = ("myocollab.sweep.cells", "torch", "myocollab.force", "myocollab.sim.participant",
                             "myocollab.experiments.force_compare")

def _init_worker(env: Mapping[str, str] | None = None) -> None:
    os.environ.update(env or {})
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass


def _local_cell(cell: Cell, upstream: dict[str, str]) -> CellOutput:
    return execute_cell(cell, upstream)


def _format_error(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}"


class LocalExecutor:
    """A process pool of ``workers`` processes (see the module docstring).

    ``env``: environment variables set in every worker (e.g. :data:`~myocollab.sweep.cells.FAULTS_ENV`).
    """

    name = "local"

    def __init__(self, workers: int | None = None, env: Mapping[str, str] | None = None) -> None:
        self.env = dict(env or {})
        self.workers = available_cores() if workers is None else int(workers)
        if self.workers < 1:
            raise ExecutorError(f"--workers must be >= 1, got {self.workers}")
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[Future[CellOutput], tuple[Cell, dict[str, str]]] = {}
        self._attempts: dict[str, int] = {}

    def start(self) -> None:
        import multiprocessing

        # forkserver: the server imports the heavy modules once, each worker is a cheap fork of it
        # (no torch thread pool exists in the server, so forking it is safe); spawn elsewhere.
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(list(_PRELOAD))
        self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_init_worker,
                                         initargs=(self.env,))

    def submit(self, cell: Cell, upstream: Mapping[str, Upstream]) -> None:
        assert self._pool is not None, "start() first"
        paths = {role: up.path for role, up in upstream.items()}
        self._futures[self._pool.submit(_local_cell, cell, paths)] = (cell, paths)
        self._attempts.setdefault(cell.id, 0)

    def poll(self, timeout_s: float) -> list[Completion]:
        if not self._futures:
            return []
        done, _ = wait(list(self._futures), timeout=timeout_s, return_when=FIRST_COMPLETED)
        out: list[Completion] = []
        broken: list[tuple[Cell, dict[str, str]]] = []
        for fut in done:
            cell, paths = self._futures.pop(fut)
            exc = fut.exception()
            if exc is None:
                out.append(Completion(cell.id, output=fut.result()))
            elif isinstance(exc, BrokenProcessPool):
                broken.append((cell, paths))
            else:
                out.append(Completion(cell.id, error=_format_error(exc)))
        if broken:
            # A dead worker breaks the whole pool: every cell still in it fails the same way.
            for fut, item in list(self._futures.items()):
                broken.append(item)
                del self._futures[fut]
            assert self._pool is not None
            self._pool.shutdown(wait=False, cancel_futures=True)
            self.start()
            for cell, paths in broken:
                self._attempts[cell.id] += 1
                if self._attempts[cell.id] > cell.max_retries:
                    out.append(Completion(cell.id, error=f"worker lost {self._attempts[cell.id]} times "
                                          f"(max_retries {cell.max_retries})", lost=True))
                else:
                    assert self._pool is not None
                    self._futures[self._pool.submit(_local_cell, cell, paths)] = (cell, paths)
        return out

    def slots(self, cpus_per_cell: float) -> int:
        """Cells that can run at once: one per worker process."""
        return self.workers

    def retries(self) -> dict[str, int]:
        return {k: v for k, v in self._attempts.items() if v}

    def shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def describe(self) -> dict[str, Any]:
        return {"executor": "local", "workers": self.workers}


# ---------------------------------------------------------------------------- ray
def _ray_cell(cell: Cell, roles: list[str], *values: CellOutput) -> CellOutput:
    _init_worker()
    return execute_cell(cell, dict(zip(roles, values, strict=True)))


def check_ray_address(address: str, timeout_s: float = 3.0) -> None:
    """Refuse a ``HOST:PORT`` that is malformed or does not accept a TCP connection (``auto`` passes)."""
    if address == "auto":
        return
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ExecutorError(f"--ray-address {address!r}: expected 'auto' or HOST:PORT (e.g. 10.0.0.5:6379)")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ExecutorError(f"--ray-address {address}: no Ray head reachable there ({exc}); start one with "
                            "'ray start --head' on that node, or omit --ray-address for a local instance") from exc


@contextlib.contextmanager
def _loopback_node_ip() -> Iterator[None]:
    """Keep a local Ray instance on 127.0.0.1.

    Ray (2.61 here) turns ``_node_ip_address="127.0.0.1"`` into the machine's reachable address
    (``ray._private.services.resolve_ip_for_localhost``), and its servers then listen on every
    interface. While the local instance starts, that resolution is skipped, so the GCS, raylet,
    object manager and workers bind 127.0.0.1 only (checked in ``run.json``'s ``node_ips`` and
    in docs/sweeps.md). A Ray without that function is left as it is.
    """
    try:
        from ray._private import services
    except ImportError:  # pragma: no cover - another Ray layout
        yield
        return
    original = getattr(services, "resolve_ip_for_localhost", None)
    if original is None:  # pragma: no cover
        yield
        return
    services.resolve_ip_for_localhost = lambda host: host  # type: ignore[assignment]
    try:
        yield
    finally:
        services.resolve_ip_for_localhost = original  # type: ignore[assignment]


class RayExecutor:
    """Ray tasks (see the module docstring).

    Parameters
    ----------
    workers : int, optional
        CPUs of the local instance started when ``address`` is None (default: the cores
        available); ignored on an existing cluster, whose resources decide.
    address : str, optional
        ``auto`` or ``HOST:PORT`` of an existing cluster; None starts a local instance on 127.0.0.1.
    env : mapping, optional
        Environment variables of the job's workers (Ray ``runtime_env``).
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None,
                 env: Mapping[str, str] | None = None) -> None:
        self.env = dict(env or {})
        self.workers = available_cores() if workers is None else int(workers)
        if self.workers < 1:
            raise ExecutorError(f"--workers must be >= 1, got {self.workers}")
        self.address = address
        self._ray: Any = None
        self._remote: Any = None
        self._refs: dict[Any, str] = {}
        self._by_key: dict[str, Any] = {}
        self._cells: dict[str, Cell] = {}
        self._started_here = False
        self.node_ips: list[str] = []
        self._cpus, self._cpus_at = float(self.workers), -1e9

    def start(self) -> None:
        if self.address is not None:
            check_ray_address(self.address)
        try:
            import ray
        except ImportError as exc:
            raise ExecutorError(RAY_HINT) from exc
        self._ray = ray
        if not ray.is_initialized():
            try:
                runtime_env = {"env_vars": self.env} if self.env else None
                if self.address is None:
                    with _loopback_node_ip():
                        ray.init(num_cpus=self.workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                                 log_to_driver=False, logging_level=logging.ERROR, runtime_env=runtime_env)
                    self.node_ips = sorted({str(n.get("NodeManagerAddress")) for n in ray.nodes()})
                else:
                    ray.init(address=self.address, log_to_driver=False, logging_level=logging.ERROR,
                             runtime_env=runtime_env)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = self.address or "a local instance"
                raise ExecutorError(f"--ray-address {where}: cannot connect to Ray ({exc})") from exc
            self._started_here = True
        self._remote = ray.remote(_ray_cell)

    def _ref_of(self, up: Upstream) -> Any:
        if up.key not in self._by_key:  # served from the cache: put it into the object store once
            from myocollab.sweep.cache import CellCache

            root = os.path.dirname(os.path.dirname(up.path))
            self._by_key[up.key] = self._ray.put(CellCache(root).load_output(up.key))
        return self._by_key[up.key]

    def submit(self, cell: Cell, upstream: Mapping[str, Upstream]) -> None:
        roles = list(upstream)
        refs = [self._ref_of(upstream[r]) for r in roles]
        opts = {"num_cpus": cell.cpus, "memory": int(cell.memory_mb) * 2**20, "max_retries": cell.max_retries,
                "retry_exceptions": False, "name": cell.id}
        ref = self._remote.options(**opts).remote(cell, roles, *refs)
        self._refs[ref] = cell.id
        self._cells[cell.id] = cell
        self._by_key[cell.key] = ref  # downstream cells get the result by reference

    def poll(self, timeout_s: float) -> list[Completion]:
        if not self._refs:
            return []
        ray = self._ray
        ready, _ = ray.wait(list(self._refs), num_returns=1, timeout=timeout_s)
        if ready:
            more, _ = ray.wait([r for r in self._refs if r not in ready], num_returns=len(self._refs) - len(ready),
                               timeout=0) if len(self._refs) > len(ready) else ([], [])
            ready = list(ready) + list(more)
        out = []
        for ref in ready:
            cid = self._refs.pop(ref)
            try:
                out.append(Completion(cid, output=ray.get(ref)))
            except ray.exceptions.RayTaskError as exc:
                cause = exc.cause if getattr(exc, "cause", None) is not None else exc
                out.append(Completion(cid, error=_format_error(cause) if isinstance(cause, BaseException) else str(exc)))
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                    ray.exceptions.OwnerDiedError) as exc:
                out.append(Completion(cid, error=f"worker lost after {self._cells[cid].max_retries} retries: "
                                      f"{type(exc).__name__}", lost=True))
            except ray.exceptions.RayError as exc:
                out.append(Completion(cid, error=f"{type(exc).__name__}: {exc}"))
        return out

    def slots(self, cpus_per_cell: float) -> int:
        """Cells that fit the cluster's CPUs at once (at least one)."""
        import time

        now = time.monotonic()
        if self._ray is not None and now - self._cpus_at > 5.0:  # the cluster may grow or shrink: re-read
            self._cpus = float(self._ray.cluster_resources().get("CPU", 1.0))
            self._cpus_at = now
        cpus = self._cpus if self._ray is not None else float(self.workers)
        return max(1, int(cpus // max(cpus_per_cell, 1e-9)))

    def retries(self) -> dict[str, int]:
        return {}  # Ray retries lost workers itself; the count is in Ray's task table

    def shutdown(self) -> None:
        if self._ray is not None and self._started_here:
            self._ray.shutdown()
        self._ray = None
        self._refs.clear()
        self._by_key.clear()

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {"executor": "ray", "address": self.address or "local instance (127.0.0.1)",
                             "node_ips": self.node_ips}
        if self._ray is not None and self._ray.is_initialized():
            d["cluster_cpus"] = float(self._ray.cluster_resources().get("CPU", 0.0))
            d["nodes"] = len([n for n in self._ray.nodes() if n.get("Alive")])
        else:
            d["workers"] = self.workers
        return d


EXECUTORS: tuple[str, ...] = ("local", "ray")


def make_executor(name: str, workers: int | None = None, ray_address: str | None = None) -> Executor:
    """The executor ``name`` (``local`` or ``ray``); not started yet."""
    if name == "local":
        if ray_address is not None:
            raise ExecutorError("--ray-address needs --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, ray_address)
    raise ExecutorError(f"--executor {name!r}: choose from {', '.join(EXECUTORS)}")

"""Compiled scalar kernels (numba), compiled lazily and cached on disk.

The hot paths (streaming features, the fuzzy classifier, ADC, GPRIL's prediction) call small
loops over a handful of numbers, where numpy's per-call overhead, not arithmetic, is the cost.
They are written as plain Python loops and compiled with :func:`numba.njit` on first use:

* ``cache=True``: the machine code is stored beside the module (``__pycache__``), so only the
  first process after an install pays the compilation (~0.1-1 s per kernel);
* ``fastmath=False`` and ``error_model="numpy"``: IEEE arithmetic in the written order, with
  division by zero giving inf/nan as in numpy (no exception), so the kernels equal the numpy
  definitions they replace bit for bit or to rounding (each is tested against its definition);
* numba is imported only when a kernel is first called (``import numba`` costs ~0.6 s).

Callers in a real-time loop call :meth:`Kernel.compiled` once at construction (this also
compiles or loads the kernel, so the first cycle carries no JIT cost) and keep the returned
dispatcher.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["Kernel", "kernel", "pack_arrays", "view1", "view2", "view3"]


class Kernel:
    """A Python function compiled by numba on first use (see the module docstring).

    Parameters
    ----------
    fn : callable
        A numba-compatible function (loops over float64 arrays and scalars).
    """

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.py_func = fn
        self.__name__ = fn.__name__
        self.__doc__ = fn.__doc__
        self._compiled: Any = None

    def compiled(self) -> Any:
        """The numba dispatcher (compiled, or loaded from the on-disk cache, on first call).

        A kernel may call other kernels (of its module or imported into it) by their global names:
        those globals are replaced by the callees' dispatchers for the compilation (numba calls
        them directly, without going back to Python), so a fused kernel reuses the arithmetic of
        the kernels it composes instead of repeating it.

        numba's on-disk cache of a function is invalidated by a change of *its* source file only,
        while the machine code of a composed kernel contains its callees'; a composed kernel is
        therefore cached under a name carrying :meth:`source_digest` (a digest of the code
        actually compiled), so editing any kernel it calls, in any file, compiles it afresh
        instead of loading stale code.
        """
        if self._compiled is None:
            import numba

            fn = self.py_func
            deps = {name: obj.compiled() for name, obj in self._deps().items()}
            if deps:
                fn = types.FunctionType(fn.__code__, {**fn.__globals__, **deps}, fn.__name__, fn.__defaults__, fn.__closure__)
                fn.__qualname__ = f"{self.py_func.__qualname__}_{self.source_digest()[:16]}"
                fn.__module__ = self.py_func.__module__
            self._compiled = numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(fn)
        return self._compiled

    def _deps(self) -> dict[str, Kernel]:
        """The kernels this one calls by global name (itself excluded)."""
        fn = self.py_func
        return {
            name: obj
            for name in fn.__code__.co_names
            if isinstance(obj := fn.__globals__.get(name), Kernel) and obj is not self
        }

    def source_digest(self) -> str:
        """SHA-256 over this kernel's code (the bytecode being compiled, with its constants and
        names) and, recursively, the digests of the kernels it calls."""
        import hashlib

        h = hashlib.sha256(_code_bytes(self.py_func.__code__))
        for name, dep in sorted(self._deps().items()):
            h.update(name.encode())
            h.update(dep.source_digest().encode())
        return h.hexdigest()

    def __call__(self, *args: Any) -> Any:
        return self.compiled()(*args)


def _code_bytes(code: types.CodeType) -> bytes:
    """A deterministic byte string of a code object: bytecode, names and constants (nested code
    objects recursively; their ``repr`` would hold memory addresses)."""
    parts = [code.co_code, repr(code.co_names).encode(), repr(code.co_varnames).encode()]
    for c in code.co_consts:
        parts.append(_code_bytes(c) if isinstance(c, types.CodeType) else repr(c).encode())
    return b"\x00".join(parts)


def kernel(fn: Callable[..., Any]) -> Kernel:
    """Decorator: ``@kernel`` makes ``fn`` a lazily compiled :class:`Kernel`."""
    return Kernel(fn)


class BufferViews:
    """Mixin for objects that keep named numpy views of their own flat buffer(s).

    A deep copy or an unpickled copy gets its own copy of the buffer, but views copied beside it
    would be detached arrays, no longer part of that buffer (the kernels write the buffer, the
    Python side reads the views). :meth:`__setstate__` therefore rebinds the views on the copy's
    buffer by calling :meth:`_bind_views`, which the class defines (and also calls once it has
    made its buffer).
    """

    def _bind_views(self) -> None:
        raise NotImplementedError

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled or deep-copied: the views are bound to the copy's own buffer again."""
        self.__dict__.update(state)
        self._bind_views()


def pack_arrays(arrays: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """One flat float64 copy of ``arrays`` (each of 1 to 3 dimensions, any may be empty) and its layout.

    Calling a compiled kernel unboxes every array argument (~0.1 us each on this class of CPU);
    a kernel that reads twenty constant arrays per call takes them as these two instead and
    views them with :func:`view1`, :func:`view2` or :func:`view3` by their dimensions (no copy).

    Returns
    -------
    flat : ndarray, shape (n,)
        The arrays' values, C order, one after the other.
    layout : ndarray, shape (len(arrays), 4), int64
        Row ``i``: the offset of array ``i`` in ``flat`` and its shape left-padded with 1s to 3
        dimensions.
    """
    rows, parts, off = [], [], 0
    for arr in arrays:
        x = np.asarray(arr, dtype=np.float64)
        if not 1 <= x.ndim <= 3:
            raise ValueError(f"pack_arrays takes arrays of 1 to 3 dimensions, got shape {x.shape}")
        shape = (1,) * (3 - x.ndim) + x.shape
        rows.append((off, *shape))
        parts.append(x.reshape(-1))
        off += x.size
    flat = np.concatenate(parts) if parts else np.zeros(0)
    return np.ascontiguousarray(flat), np.array(rows, dtype=np.int64).reshape(-1, 4)


@kernel
def view1(flat: np.ndarray, layout: np.ndarray, i: int) -> np.ndarray:  # pragma: no cover - numba
    """Entry ``i`` (1-D) of a :func:`pack_arrays` buffer, a view of ``flat`` (a slice: ~free)."""
    return flat[layout[i, 0] : layout[i, 0] + layout[i, 3]]


@kernel
def view2(flat: np.ndarray, layout: np.ndarray, i: int) -> np.ndarray:  # pragma: no cover - numba
    """Entry ``i`` (2-D) of a :func:`pack_arrays` buffer, a (d1, d2) view of ``flat`` (~35 ns: the reshape)."""
    o, d1, d2 = layout[i, 0], layout[i, 2], layout[i, 3]
    return flat[o : o + d1 * d2].reshape((d1, d2))


@kernel
def view3(flat: np.ndarray, layout: np.ndarray, i: int) -> np.ndarray:  # pragma: no cover - numba
    """Entry ``i`` (3-D) of a :func:`pack_arrays` buffer, a (d0, d1, d2) view of ``flat``."""
    o, d0, d1, d2 = layout[i, 0], layout[i, 1], layout[i, 2], layout[i, 3]
    return flat[o : o + d0 * d1 * d2].reshape((d0, d1, d2))

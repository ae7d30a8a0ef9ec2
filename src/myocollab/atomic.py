"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

The one place in myocollab that does this. A reader of ``path`` sees either the old file or the
complete new one, never a half-written file, and an exception while writing leaves the old file
untouched and no temporary file behind.

* :func:`atomic_path`: a context manager yielding a temporary path for any writer
  (``np.savez``, ``fig.savefig``, ``torch.save``, ...).
* :func:`write_text_atomic`, :func:`write_bytes_atomic`, :func:`write_json_atomic`: the common cases.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success move it onto ``path``.

    The temporary file ``.<name>.<random>.tmp<suffix>`` exists (empty) when yielded, so writers
    may open it or overwrite it. Its name keeps the target's suffix (some writers, e.g.
    ``np.savez`` or ``fig.savefig``, look at it). On success its permissions become the usual
    ``0666 & ~umask`` (``mkstemp`` makes ``0600``) and it replaces ``path``; on any exception it is
    removed and ``path`` is left untouched. The target's parent folder is created if missing.

    Parameters
    ----------
    path : str or PathLike
        Final file path.

    Yields
    ------
    Path
        The temporary file to write.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp" + target.suffix, dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`); newlines are written as given.

    Returns
    -------
    Path
        ``path``.
    """
    target = Path(path)
    with atomic_path(target) as tmp, open(tmp, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return target


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`).

    Returns
    -------
    Path
        ``path``.
    """
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return target


def write_json_atomic(path: str | os.PathLike[str], obj: Any, **json_kwargs: Any) -> Path:
    """Write ``obj`` as JSON (UTF-8, no trailing newline) to ``path`` atomically.

    Parameters
    ----------
    path : str or PathLike
        Final file path.
    obj : Any
        JSON-serialisable object.
    **json_kwargs
        Passed to :func:`json.dumps`; the defaults are ``indent=2, sort_keys=True, default=str``
        (pass ``sort_keys=False`` to keep insertion order, ``default=None`` to raise on objects
        JSON cannot encode). ``allow_nan`` keeps json's default (``True``: NaN is written as ``NaN``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    TypeError, ValueError
        From :func:`json.dumps`, before anything is written.
    """
    kwargs: dict[str, Any] = {"indent": 2, "sort_keys": True, "default": str}
    kwargs.update(json_kwargs)
    text = json.dumps(obj, **kwargs)  # serialise first: an unencodable object never touches the disk
    return write_text_atomic(path, text)

"""Re-export of :mod:`myocollab.atomic` (the owner of atomic file writes) for older imports."""

from __future__ import annotations

from myocollab.atomic import atomic_path, write_bytes_atomic, write_json_atomic, write_text_atomic

__all__ = ["atomic_path", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]

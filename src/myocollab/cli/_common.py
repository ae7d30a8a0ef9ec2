"""Helpers shared by the CLI modules: seeding, console, and error exits."""

from __future__ import annotations

import random
from typing import NoReturn

import numpy as np
import typer
from rich.console import Console

console = Console(soft_wrap=True)
err_console = Console(stderr=True, soft_wrap=True)

#: Exit code for invalid input (bad file, failed validation, bad option values).
EXIT_INVALID = 2


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy's legacy global RNG and torch. Only the CLI calls this."""
    random.seed(seed)
    np.random.seed(seed % (2**32))  # noqa: NPY002 - the one place that seeds the legacy global RNG
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass


def fail(message: str, code: int = EXIT_INVALID) -> NoReturn:
    """Print ``message`` in red on stderr and exit with ``code``."""
    err_console.print(f"[bold red]error:[/] {message}")
    raise typer.Exit(code)

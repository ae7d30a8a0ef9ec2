"""Stand-ins shared by the control tests."""

from __future__ import annotations

import numpy as np


class EchoController:
    """Records the (force, dforce) it is given and commands force / 1000; ``nonfinite_commands_``
    is a counter the wrappers must pass through."""

    def __init__(self, nonfinite_commands: int = 0) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.resets = 0
        self.nonfinite_commands_ = nonfinite_commands

    def reset(self) -> None:
        self.resets += 1

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.seen.append((f.copy(), df.copy()))
        return f / 1000.0

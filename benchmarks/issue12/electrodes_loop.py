"""A force model in the loop on the eight-electrode myoArm participant, fed all or only the first six channels.

Usage::

    .venv/bin/python benchmarks/issue12/electrodes_loop.py MODEL OUT_DIR [--channels 6] [--trials 30]

Runs ``run_assembly_compare`` (what ``myocollab assembly compare --force-model MODEL --arm
myoarm+bra+trilat --trials 30 --controllers ADC --train-budget smoke`` runs: participant 1, training
seed 0, the paper's reward reading) with MODEL in the loop; with ``--channels 6`` the environment's
eight-channel EMG chunks are cut to their first six columns (the paper's electrodes, in
``config.MUSCLE_NAMES`` order) before the model sees them, so a model fitted on the same
calibration session without brachialis and lateral triceps runs on the same participant, trials
and EMG as the eight-channel one. The command line cannot do this (the model would be refused for
its channel count), hence this script.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.cli._common import seed_everything
from myocollab.experiments.assembly_compare import run_assembly_compare
from myocollab.experiments.force_ensemble import ensemble_factory
from myocollab.force import load_model
from myocollab.rig import Rig

ARM = "myoarm+bra+trilat"


class FirstChannels:
    """A ForceSource that passes only the first ``n`` EMG columns to ``inner``."""

    def __init__(self, inner: Any, n: int) -> None:
        self.inner, self.n = inner, n

    def reset(self) -> None:
        self.inner.reset()

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        return self.inner.update(np.ascontiguousarray(emg[:, : self.n]), angles)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--channels", type=int, default=8, choices=(6, 8))
    ap.add_argument("--trials", type=int, default=30)
    a = ap.parse_args()
    seed_everything(0)  # as the CLI does (--seed 0)
    torch.set_num_threads(1)
    n_model = len(load_model(a.model).spec_.emg_names)
    if n_model != a.channels:
        raise SystemExit(f"{a.model} takes {n_model} EMG channels, --channels is {a.channels}")
    rig = Rig.build(arm=ARM)
    inner = ensemble_factory([a.model], fs_hz=rig.timing.emg_fs_hz)
    factory = (lambda: FirstChannels(inner(), 6)) if a.channels == 6 else inner
    res = run_assembly_compare(a.out, trials=a.trials, participants=1, budget="smoke", seed=0, include=["ADC"],
                               force_source_factories=[factory], arm=ARM, rig=rig)
    print((a.out / "assembly_compare.md").read_text())
    print(f"wall {res['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

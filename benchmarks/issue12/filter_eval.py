"""ADC through the control-path filters (low-pass, descent deadband) on one participant (issue 12, screening).

Usage: ``.venv/bin/python benchmarks/issue12/filter_eval.py MODEL PSEED SPECS TRIALS OUT.jsonl``.
MODEL: a calibrated force-model folder (estimated path), several joined by ``+`` (their
estimates averaged every cycle: a seed ensemble), or ``true`` (true force + sensor noise).
SPECS: comma-separated ``TAU:AXES:DEADBAND[:DOWN]`` settings, e.g. ``0:xyz:3,0.1:xyz:3,0:xyz:3:2.5``:
``TAU`` the low-pass time constant, s (0 = no low-pass), ``AXES`` ``xyz`` or ``xy``,
``DEADBAND`` the descent deadband's ``lateral_n``, N (0 = none), ``DOWN`` its ``down_n``, N
(default 4). ADC is built as ``assembly
compare`` builds it (smoke budget; ADC does not train), wrapped by ``assembly compare``'s
``wrap_controller`` (low-pass first, then the deadband), with the ensemble of ``assembly compare
--force-model A,B,C`` (``ensemble_factory``), and evaluated on ``TRIALS`` seeded trials with
``evaluate_controller``; one JSON line per setting appended to OUT.jsonl.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import torch
from deadband_eval import outcome_row  # benchmarks/issue12 is on sys.path when a script runs

from myocollab.control.deadband import DescentDeadband
from myocollab.control.evaluation import evaluate_controller
from myocollab.control.lowpass import ForceLowPass
from myocollab.control.registry import BUDGETS, BuildContext, build_controller
from myocollab.experiments.assembly_compare import prepare_participant, wrap_controller
from myocollab.experiments.force_ensemble import ensemble_factory


def force_source_factory(model: str) -> Any:
    """None for ``true``; else :func:`~myocollab.experiments.force_ensemble.ensemble_factory` of the
    ``+``-joined model folders (one folder: the plain streaming factory)."""
    return None if model == "true" else ensemble_factory(model.split("+"), fs_hz=1000.0)


def main() -> None:
    torch.set_num_threads(1)
    model, pseed, specs, trials, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]
    fsf = force_source_factory(model)
    setup = prepare_participant(pseed, force_source_factory=fsf)
    ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["smoke"], 0, None, None, setup.reward)
    adc, _ = build_controller("ADC", ctx)
    for spec in specs.split(","):
        tau_s, axes, lat, *rest = spec.split(":")
        tau, db = float(tau_s), float(lat)
        down = float(rest[0]) if rest else DescentDeadband(1.0).down_n
        ctl = wrap_controller(adc, DescentDeadband(db, down_n=down) if db else None,
                              ForceLowPass(tau, axes=axes) if tau else None)
        t0 = time.perf_counter()
        res, _ = evaluate_controller("ADC", ctl, setup.env_factory, setup.criteria, trials)
        row = {"model": model, "participant": pseed, "tau_s": tau, "axes": axes, "lateral_n": db, "down_n": down,
               **outcome_row(res, trials, t0)}
        print(json.dumps(row), flush=True)
        with open(out, "a") as fh:
            fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()

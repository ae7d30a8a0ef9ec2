"""Sweeps at scale: many participants, seeds, force models and controllers as independent cells.

A sweep config (TOML, :mod:`myocollab.sweep.config`) becomes a frozen :class:`SweepSpec`; its
expansion is a small graph of cells (:mod:`myocollab.sweep.cells`): one ``recordings`` cell per
participant (calibration and test sessions), one ``force`` cell per participant x seed x model
(calibrate, evaluate on the test session), one ``controller`` cell per participant x seed x
controller x force path (train, evaluate on the seeded assembly trials). Finished cells live in a
content-addressed cache (:mod:`myocollab.sweep.cache`); executors (:mod:`myocollab.sweep.executors`:
a local process pool, or Ray) run the rest; :mod:`myocollab.sweep.aggregate` builds Table 3 over
participants, Table 5, a figure and ``summary.json``.

This package sits at the edge beside :mod:`myocollab.experiments`: it wires the library's public
functions and holds no algorithm; nothing below it imports it.
"""

from __future__ import annotations

from myocollab.sweep.config import SweepConfigError, SweepSpec, load_sweep_config, parse_sweep_config

__all__ = ["SweepConfigError", "SweepSpec", "load_sweep_config", "parse_sweep_config"]

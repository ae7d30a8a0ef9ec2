"""myocollab.sim.assembly: the collaborative peg-in-hole world.

The Gymnasium environment ``myocollab/CollabAssembly-v0``
(:class:`~myocollab.sim.assembly.env.CollabAssemblyEnv`) is registered by ``import myocollab``.
"""

from __future__ import annotations

from myocollab import ENV_ID
from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.follower import FollowerParams, HumanFollower
from myocollab.sim.assembly.operator import PHASES, OperatorParams, SimulatedOperator
from myocollab.sim.assembly.physics import AssemblyPhysics
from myocollab.sim.assembly.task import TrialRecord, assembly_error_mm

__all__ = [
    "ENV_ID",
    "PHASES",
    "AssemblyConfig",
    "AssemblyPhysics",
    "FollowerParams",
    "HumanFollower",
    "OperatorParams",
    "SimulatedOperator",
    "TrialRecord",
    "assembly_error_mm",
]

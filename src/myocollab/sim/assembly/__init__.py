"""myocollab.sim.assembly: the collaborative peg-in-hole world.

Importing this package registers the Gymnasium environment ``myocollab/CollabAssembly-v0``
(:class:`~myocollab.sim.assembly.env.CollabAssemblyEnv`).
"""

from __future__ import annotations

import gymnasium as gym

from myocollab.sim.assembly.config import AssemblyConfig
from myocollab.sim.assembly.follower import FollowerParams, HumanFollower
from myocollab.sim.assembly.operator import PHASES, OperatorParams, SimulatedOperator
from myocollab.sim.assembly.physics import AssemblyPhysics
from myocollab.sim.assembly.task import TrialRecord, assembly_error_mm

ENV_ID = "myocollab/CollabAssembly-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="myocollab.sim.assembly.env:CollabAssemblyEnv")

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

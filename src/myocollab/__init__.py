"""myocollab: EMG-driven human-robot collaboration.

Data flows one way: ``data -> signals -> force -> control -> runtime``; ``sim`` is the
simulated world the others plug into; ``experiments``, ``report`` and ``cli`` sit at the edge.

Importing the package registers the Gymnasium environment :data:`ENV_ID`::

    import gymnasium, myocollab
    env = gymnasium.make("myocollab/CollabAssembly-v0")
"""

from __future__ import annotations

__version__ = "0.1.0"

#: Gymnasium id of the collaborative assembly environment
#: (:class:`myocollab.sim.assembly.env.CollabAssemblyEnv`).
ENV_ID = "myocollab/CollabAssembly-v0"


def _register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium, as Gymnasium packages do on import.

    Only the entry point is recorded: MuJoCo and the environment module load on the first
    ``gymnasium.make(ENV_ID)``.
    """
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="myocollab.sim.assembly.env:CollabAssemblyEnv")


_register_envs()

"""The simulated participant: arm backends, muscle sharing, EMG and sensor synthesis.

``Participant(seed)`` is one seeded person; ``Participant.simulate_session`` records the
free-guiding protocol of the paper's section 2.1.1, ``Participant.stream`` gives the
chunk-by-chunk closed-loop interface used by the assembly environment and the LSL simulator.
"""

from myocollab.sim.participant.backends import available_arms, make_arm, register_arm
from myocollab.sim.participant.base import ArmModel
from myocollab.sim.participant.config import NeuromuscularParams, ParticipantConfig
from myocollab.sim.participant.participant import Participant
from myocollab.sim.participant.stream import ParticipantStream, StreamChunk

__all__ = [
    "ArmModel",
    "NeuromuscularParams",
    "Participant",
    "ParticipantConfig",
    "ParticipantStream",
    "StreamChunk",
    "available_arms",
    "make_arm",
    "register_arm",
]

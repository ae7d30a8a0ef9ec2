"""myocollab: EMG-driven human-robot collaboration.

Data flows one way: ``data -> signals -> force -> control -> runtime``; ``sim`` is the
simulated world the others plug into; ``experiments``, ``report`` and ``cli`` sit at the edge.
"""

__version__ = "0.1.0"

"""myocollab.sim.participant."""

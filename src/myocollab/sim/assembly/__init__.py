"""myocollab.sim.assembly."""

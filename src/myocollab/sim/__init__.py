"""myocollab.sim."""

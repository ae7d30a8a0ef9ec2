"""myocollab.experiments."""

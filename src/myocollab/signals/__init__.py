"""myocollab.signals."""

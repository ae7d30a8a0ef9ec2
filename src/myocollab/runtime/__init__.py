"""myocollab.runtime."""

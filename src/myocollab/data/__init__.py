"""myocollab.data."""

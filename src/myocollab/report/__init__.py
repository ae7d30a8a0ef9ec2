"""myocollab.report."""

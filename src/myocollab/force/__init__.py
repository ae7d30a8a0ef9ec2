"""myocollab.force."""

"""myocollab.skill."""

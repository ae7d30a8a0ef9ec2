"""myocollab.control."""

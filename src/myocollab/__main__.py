"""``python -m myocollab`` runs the command-line interface."""

from myocollab.cli import main

main()

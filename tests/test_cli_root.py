"""The root command answers."""

from __future__ import annotations

from typer.testing import CliRunner

from myocollab.cli import app


def test_version() -> None:
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == "0.1.0"


def test_arm_help_names_every_arm_backend() -> None:
    """The ``--arm`` help of every command lists each registered arm backend (no stale list)."""
    import re

    from myocollab.cli._common import ARM_NAMES_HELP
    from myocollab.sim.participant import available_arms

    missing = [a for a in available_arms() if not re.search(rf"(?<![\w+]){re.escape(a)}(?![\w+])", ARM_NAMES_HELP)]
    assert missing == [], f"--arm help does not name {missing}"

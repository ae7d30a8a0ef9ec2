"""The root command answers."""

from __future__ import annotations

from typer.testing import CliRunner

from myocollab.cli import app


def test_version() -> None:
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == "0.1.0"


def test_arm_help_names_every_arm_backend() -> None:
    """The ``--arm`` help of every command lists each arm backend the package ships (no stale list).

    The backends are listed in a fresh interpreter: other tests register throw-away arms in this one.
    """
    import json
    import re
    import subprocess
    import sys

    from myocollab.cli._common import ARM_NAMES_HELP

    code = "import json; from myocollab.sim.participant import available_arms; print(json.dumps(available_arms()))"
    arms = json.loads(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                     timeout=120).stdout)
    assert "light" in arms and "myoarm" in arms
    missing = [a for a in arms if not re.search(rf"(?<![\w+]){re.escape(a)}(?![\w+])", ARM_NAMES_HELP)]
    assert missing == [], f"--arm help does not name {missing}"

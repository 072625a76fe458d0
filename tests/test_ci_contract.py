"""CI runs exactly what README tells a new user to run, and the suite's time limits are in force."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_test_command() -> str:
    text = (ROOT / "README.md").read_text()
    match = re.search(r"Install and run the tests:\s*```bash\n(.+?)\n```", text, re.S)
    assert match, "README.md: no ```bash block after 'Install and run the tests:'"
    return match.group(1).strip()


def test_ci_runs_readmes_test_command_verbatim() -> None:
    command = readme_test_command()
    assert 'pip install -q -e ".[test]"' in command and "pytest" in command
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert command in lines, f".ci/run does not contain README's test command {command!r}"


def test_every_test_has_a_time_limit(request) -> None:
    """pytest-timeout (a test dependency) is active with a per-test limit: nothing can hang CI."""
    assert request.config.pluginmanager.hasplugin("timeout"), "pytest-timeout is not installed"
    assert 0 < float(request.config.getini("timeout")) <= 300
    assert '"pytest-timeout' in (ROOT / "pyproject.toml").read_text()

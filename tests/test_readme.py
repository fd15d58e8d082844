"""The README's two commands and .ci/run: CI must prove what the README tells a new user."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## The two commands", 1)[1].split("\n## ", 1)[0]
    return [line.strip() for line in section.splitlines() if line.startswith("    ")]


def test_readme_has_install_and_test_commands():
    cmds = _readme_commands()
    installs = [c for c in cmds if "pip install" in c]
    tests = [c for c in cmds if c.startswith("python3 -m pytest")]
    assert len(installs) == 1 and len(tests) == 1, cmds
    for step in ("escape sweep", "escape analyze", "escape figures"):
        assert step in installs[0], (step, installs[0])


def test_ci_runs_the_readme_commands_in_a_fresh_venv():
    cmds = _readme_commands()
    install = next(c for c in cmds if "pip install" in c)
    pip = re.search(r"python3 -m pip install [^&]+", install).group(0).strip()
    test = next(c for c in cmds if c.startswith("python3 -m pytest"))
    ci = (ROOT / ".ci" / "run").read_text()
    lines = [line.strip() for line in ci.splitlines() if not line.strip().startswith("#")]
    assert any(line.startswith("python3 -m venv") for line in lines), "CI must use a fresh venv"
    assert any(line.startswith("python3 -m pip install") and line.replace(" -q", "") == pip
               for line in lines), (pip, lines)
    assert test in lines, (test, lines)
    assert "exit 5" not in ci and '"$rc" -eq 5' in ci  # pytest's "no tests" exit must fail CI


def test_test_extra_declares_what_the_tests_import():
    """sympy and psutil were missing once: a fresh venv then collected no test at all."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    reqs = cfg["project"]["optional-dependencies"]["test"]
    extra = {re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0].lower() for r in reqs}
    imported = set()
    for f in (ROOT / "tests").glob("*.py"):
        pattern = r"^\s*(?:import|from) (sympy|psutil|hypothesis|dask|pytest)\b"
        imported |= set(re.findall(pattern, f.read_text(), flags=re.M))
    assert imported <= extra, imported - extra

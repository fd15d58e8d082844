"""The README's two commands and .ci/run: CI must prove what the README tells a new user."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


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
    for f in (ROOT / "tests").rglob("*.py"):
        pattern = r"^\s*(?:import|from) (sympy|psutil|hypothesis|dask|pytest)\b"
        imported |= set(re.findall(pattern, f.read_text(), flags=re.M))
    assert imported <= extra, imported - extra


def _readme_python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_python_example_runs(tmp_path):
    """The README's Python code runs as printed, in a fresh interpreter (so ``import escape``
    meets nothing imported before), in an empty folder (it writes its archive there). The
    example asserts its own round trip; here its printed numbers are checked against theory:
    r = 0.3, 1/I = 66.7, s = +1 has S/dU = 0.9710 (docs/results.md, quick table)."""
    import os
    import subprocess
    import sys

    blocks = _readme_python_blocks()
    assert len(blocks) >= 1 and "escape.run_simulation" in blocks[0]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.setdefault("WARP_CACHE_PATH", "/tmp/warpcache-archive")
    for code in blocks:
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                             timeout=600, env=env)
        assert out.returncode == 0, out.stderr[-3000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith(("T = ", "S/dU = "))]  # not Warp's banner
    assert len(lines) == 2, out.stdout
    T, err, n = re.fullmatch(r"T = (\d+) \+- (\d+) \((\d+) escapes\)", lines[0]).groups()  # noqa: N806
    assert int(n) >= 500 and int(err) == round(int(T) / int(n) ** 0.5)  # stderr = T / sqrt(escapes)
    assert re.fullmatch(r"S/dU = 0\.9710, so Z = \d+\.\d", lines[1]), lines[1]
    assert (tmp_path / "one_run.h5").is_file()

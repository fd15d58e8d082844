"""The package root's public names (issue 33, item 2): no name is both a function and a module.

``escape.simulate`` used to be the run function on first access and the module
``escape.simulate`` after anything had imported it; ``from escape import simulate`` gave the
module. Each check runs in a fresh interpreter, since what is imported already changes what
an attribute lookup finds.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import escape

ROOT = Path(__file__).resolve().parents[2]


def _fresh(code: str) -> dict:
    """Run ``code`` (which prints one JSON object) in a new interpreter; return the object."""
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_escape_simulate_is_the_module_on_first_access_and_after():
    """Three ways to it, in the order a user meets them; the run function has a name of its own."""
    got = _fresh(
        "import json, sys, types, escape; first = escape.simulate; "
        "from escape import simulate as s2; import escape.simulate as m; "
        "from escape import run_simulation; "
        "print(json.dumps({'first': isinstance(first, types.ModuleType), 'same': first is m is s2, "
        "'name': first.__name__, 'callable': callable(first), 'run': run_simulation is m.simulate, "
        "'attr': escape.run_simulation is m.simulate, "
        "'fn': run_simulation.__module__ + '.' + run_simulation.__qualname__}))")
    assert got == {"first": True, "same": True, "name": "escape.simulate", "callable": False, "run": True,
                   "attr": True, "fn": "escape.simulate.simulate"}


def test_import_escape_and_theory_load_no_warp():
    """The root's names that need Warp load it on first use only; submodules that are not
    imported yet are imported on attribute access (escape.wkb without ``import escape.wkb``)."""
    got = _fresh(
        "import json, sys, escape; p = escape.Problem.from_groups(0.0006, 0.3, 0.015); "
        "S = escape.wkb.action(escape.wkb.WKBParams.from_problem(p)).S_over_dU; "
        "mods = sorted(m for m in sys.modules if m.split('.')[0] == 'warp' or m in ('escape.simulate', "
        "'escape.kernels')); "
        "print(json.dumps({'loaded': mods, 'S': S, 'listed': 'run_simulation' in dir(escape)}))")
    assert got["loaded"] == [] and got["listed"]  # (the first test shows run_simulation loads it)
    # r = 0.3, 1/I = 66.7, s = +1: 0.9710 in docs/results.md's quick table (printed to 4 decimals)
    assert abs(got["S"] - 0.9710) < 5e-5


def test_no_root_name_is_also_a_submodule():
    """Every public name of the root (its globals and ``__all__``) differs from every submodule's
    name, and so do the public names of the subpackages from their own submodules."""
    subs = {m.name for m in pkgutil.iter_modules(escape.__path__)}
    assert {"simulate", "wkb", "archive", "sweep", "cli"} <= subs  # the walk finds the submodules
    names = set(escape.__all__) | {n for n in vars(escape) if not n.startswith("_")}
    # vars() also holds the submodules imported so far (bound by the import system): not names of ours
    names -= {n for n, v in vars(escape).items() if type(v).__name__ == "module"}
    assert not names & subs, names & subs
    assert not set(escape.__all__) & subs
    for pkg in ("archive", "sweep", "wkb", "cli"):
        mod = __import__(f"escape.{pkg}", fromlist=["__all__"])
        own = {m.name for m in pkgutil.iter_modules(mod.__path__)}
        assert not set(getattr(mod, "__all__", ())) & own, (pkg, set(mod.__all__) & own)


def test_unknown_root_name_is_an_attribute_error():
    import pytest

    with pytest.raises(AttributeError, match="no attribute 'simulation'"):
        escape.simulation  # noqa: B018
    assert "run_simulation" in dir(escape)


def test_python_dash_m_escape_is_the_escape_command():
    """``python -m escape`` runs ``escape.cli.main``: the version line and a usage error's exit 2."""
    import escape

    ok = subprocess.run([sys.executable, "-m", "escape", "--version"], cwd=ROOT, capture_output=True,
                        text=True, timeout=120)
    assert (ok.returncode, ok.stdout.strip()) == (0, f"escape {escape.__version__}")
    bad = subprocess.run([sys.executable, "-m", "escape", "action", "--noise", "gauss"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1

"""The package list of pyproject.toml names every package folder (a wheel built from it, not
only the editable install, must contain all of them)."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_package_folder_is_listed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    dirs = cfg["package-dir"]
    found = set()
    for name, folder in dirs.items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            pkg = ".".join([name, *init.parent.relative_to(base).parts])
            # a folder mapped on its own (escape.kernels = kernels/) counts under its own mapping,
            # not under escape/ where a link may show it
            if pkg == name or pkg not in dirs:
                found.add(pkg)
    assert "escape.kernels" in found
    assert found == listed, f"pyproject.toml packages {sorted(listed)} != package folders {sorted(found)}"

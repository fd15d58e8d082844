"""Command line entry point ``escape``: one module per subcommand in this package.

Every input is validated (into a ``Problem`` or a sweep spec) before anything runs or is
written; a bad value prints one line ``escape: error: ...`` and exits with status 2.
Each subcommand module provides ``register(subparsers)`` that adds its parser and sets
``func`` to a handler ``(args) -> int``.
"""

from __future__ import annotations

import argparse
import sys
from importlib import import_module

__all__ = ["main", "build_parser"]

#: Subcommand modules, in the order ``escape --help`` lists them.
COMMANDS = ("simulate", "action", "sweep", "analyze", "figures")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="escape",
        description="Noise-induced escape under Poisson shot noise: simulation and WKB theory.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        import_module(f".{name}", __name__).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"escape: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("escape: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

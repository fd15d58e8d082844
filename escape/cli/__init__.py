"""Command line entry point ``escape``: one module per subcommand in this package.

Every input is validated (into a ``Problem`` or a sweep spec) before anything runs or is
written; a bad value prints one line ``escape: error: ...`` and exits with status 2. A
failure of the file system that no check could foresee prints one line and exits with 1.
Each subcommand module provides ``register(subparsers)`` that adds its parser with
``common.add_command`` (its ``--help`` description: the module docstring after its headline) and
sets ``func`` to a handler ``(args) -> int``.
"""

from __future__ import annotations

import argparse
import sys
from importlib import import_module

__all__ = ["main", "build_parser"]

#: Subcommand modules, in the order ``escape --help`` lists them (a new one: its module here).
COMMANDS = ("simulate", "exact", "action", "sweep", "analyze", "info", "figures", "junction", "infer")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from .common import one_line_errors

    parser = argparse.ArgumentParser(
        prog="escape",
        description="Noise-induced escape under Poisson shot noise: simulation and WKB theory.")
    parser.add_argument("--version", action="version", version=f"escape {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        import_module(f".{name}", __name__).register(sub)
    for p in (parser, *sub.choices.values()):  # every usage error in one line, exit 2
        one_line_errors(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    import contextlib

    from .common import results_to

    args = build_parser().parse_args(argv)
    # stdout carries results only: Warp's banner and module-load lines go to stderr.
    results_to(sys.stdout)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            return args.func(args)
    except ValueError as exc:
        print(f"escape: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("escape: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout left (escape info A.h5 | head): no message
        import os

        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit's flush
        except (OSError, ValueError):
            pass
        return 141  # 128 + SIGPIPE, what a shell reports for a command its pipe closed
    except OSError as exc:  # a file-system failure the checks could not foresee (disk full, ...)
        text = " ".join(str(exc).split()) or type(exc).__name__
        name = getattr(exc, "filename", None)
        where = f"{name}: " if name and str(name) not in text else ""
        print(f"escape: error: {where}{text}", file=sys.stderr)
        return 1
    finally:
        results_to(None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

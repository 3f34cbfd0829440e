"""The ``plazer`` command line.

Each subcommand lives in its own module under :mod:`plazer.commands` and exposes ``register(subparsers)``;
this file discovers them, so adding a command never means editing a shared list.  Every failure that is the
user's input (a :class:`plazer.errors.PlazerError`) becomes one line on stderr and exit code 2; exit code 1
means the command ran but its result failed a check it was asked to make.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import __version__, commands
from .errors import PlazerError

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="plazer",
        description="PLazeR planar laser rangefinder: demo, detection, simulation, builds and calibration.",
    )
    parser.add_argument("--version", action="version", version=f"plazer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        rc = args.func(args)
    except PlazerError as e:
        print(f"plazer {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"plazer {args.command}: interrupted", file=sys.stderr)
        return 130
    return EXIT_OK if rc is None else int(rc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""`fts-control`: one command-line entry point; each sub-command lives in its own module.

A module listed in COMMAND_MODULES defines ``add_parser(subparsers)`` which registers its
sub-command and sets ``handler=function(args) -> int`` (the exit status) as a default.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = (
    "fts_control.commands.benchmark",
    "fts_control.commands.simulate",
    "fts_control.commands.params",
    "fts_control.commands.study",
    "fts_control.commands.record_tools",
    "fts_control.commands.bringup", "fts_control.commands.bench_graph", "fts_control.commands.soak",
    "fts_control.commands.montecarlo",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fts-control",
        description="Fixed-time sliding-mode control of a saturated uncertain manipulator (Nie et al. 2023).",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMAND_MODULES:
        importlib.import_module(module).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())

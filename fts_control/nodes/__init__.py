"""Thin rclpy adapters, one module per executable (the list: :mod:`fts_control.nodes.executables`).

Started as an executable, a node that gets Ctrl-C while it is still importing its dependencies
(before rclpy takes over SIGINT in ``process.init``) ends quietly with status 0 instead of a
KeyboardInterrupt traceback.
"""

import os
import signal
import sys

from .executables import NODES


def _stopped_while_starting(signum, frame):
    raise SystemExit(0)


def _started_as_a_node() -> bool:
    """Run as ``controller_node`` (a console script) or ``python -m fts_control.nodes.controller_node``."""
    argv = getattr(sys, "orig_argv", sys.argv)
    modules = [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == "-m"]
    if modules:
        return modules[0].rpartition(".")[2] in NODES
    return bool(sys.argv) and os.path.splitext(os.path.basename(sys.argv[0]))[0] in NODES


if _started_as_a_node():
    signal.signal(signal.SIGINT, _stopped_while_starting)

"""A node's process: rclpy init (with SCHED_FIFO when asked), spin, a bounded teardown, exit status.

A process runs one node, or several on one executor (observer_controller_node)."""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import threading
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..core.parameters import ParameterError
from ..exit_codes import EXIT_PARAMETER_ERROR
from .arguments import NodeOptions, parse_node_arguments

TEARDOWN_TIMEOUT = 2.0  # s for rclpy's teardown once a node's work is out (bring-up's grace is 5 s)


def run_node(factory: Callable[[NodeOptions], Node | Sequence[Node]], name: str, argv: Sequence[str] | None = None) -> int:
    """``main()`` of every graph node: its options, then :func:`run_process`."""
    argv = list(sys.argv if argv is None else argv)
    options = parse_node_arguments(argv)
    return run_process(lambda: factory(options), name, argv, options.priority)


def run_process(build: Callable[[], Node | Sequence[Node]], name: str, argv: Sequence[str], priority: int = 0,
                refused: tuple[type[Exception], ...] = (ParameterError,), refused_status: int = EXIT_PARAMETER_ERROR) -> int:
    """init, build the node (or nodes), spin (:func:`spin`), call each node's ``close()`` if it
    has one (the recorder's file is complete from there on), tear down.

    Exits ``refused_status`` with the one-line message when building raises one of ``refused``;
    0 on SIGINT/SIGTERM, at any moment from init on, without a traceback.
    """
    try:
        init(argv, priority)
    except KeyboardInterrupt:  # Ctrl-C before init handled SIGINT
        return 0
    nodes: list[Node] = []
    try:
        try:
            built = build()
            nodes = [built] if isinstance(built, Node) else list(built)
        except refused as error:
            rclpy.logging.get_logger(name).fatal(str(error))
            return refused_status
        gc.freeze()  # what start-up built is never collected: later collections scan only the run's objects
        spin(nodes)
    except ExternalShutdownException:
        pass
    except RuntimeError as error:  # rclpy's error for an entity of a context that was shut down
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM while the node was still being built invalidated the context: a normal stop
        rclpy.logging.get_logger(name).debug(f"stopped while starting: {error}")
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        tear_down(nodes)
        # The process only exits from here. Python's finalization gives SIGINT its default action
        # back (the process killed, status -2) unless it is ignored, and ending the middleware
        # after it takes tens of milliseconds: a second Ctrl-C then changes nothing.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return 0


#: SIGINT (a terminal's Ctrl-C) and SIGTERM (bring-up, launch): either stops the node.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """What SIGINT/SIGTERM asked of this process, in Python's own handler (:func:`init`).

    rclpy's signal handler is never installed (``SignalHandlerOptions.NO``): it shuts the
    contexts down from a thread of its own, which, within milliseconds of an EventsExecutor's
    first ``spin_once``, races the executor registering its callbacks with the middleware and
    can abort the process (docs/topics.md, "Stopping"). Python runs this handler on
    the main thread between two bytecodes. From the spin on it only records the request:
    :func:`spin` ends its loop at the next return of ``spin_once`` (at most its 0.1 s timeout
    later) and the process tears down as after any stop. Before the spin (start-up, the wait for
    robot_description, replay's schedule) it has rclpy's default context shut down, which ends
    rclpy's waits as rclpy's handler would: from a thread of its own, since the main thread it
    interrupted may hold the context's lock (a Ctrl-C inside the EventsExecutor's constructor,
    which registers with the context, would deadlock a shutdown on the main thread), and
    :func:`spin` waits for that thread before it builds the executor.
    """

    def __init__(self) -> None:
        self.requested = False
        self.spun = False  # spin() has begun: a signal only records the request
        self.shutdown: threading.Thread | None = None

    def handle(self, signum, frame) -> None:
        self.requested = True
        if not self.spun and self.shutdown is None:
            self.shutdown = threading.Thread(target=rclpy.try_shutdown, name="fts_control-stop", daemon=True)
            self.shutdown.start()

    def begin_spin(self) -> bool:
        """From here on a signal only records the request; True unless one came already (a
        shutdown it started has then ended)."""
        self.spun = True
        if self.shutdown is not None:
            self.shutdown.join()
        return not self.requested


STOP = StopRequest()


def init(argv: Sequence[str] | None, priority: int = 0) -> None:
    """rclpy.init without rclpy's signal handlers: SIGINT and SIGTERM go to :class:`StopRequest`;
    SIGUSR1 dumps the process's Python stacks to its log (bring-up sends it to a node that has
    not exited 5 s after SIGTERM, before it SIGKILLs it).

    ``priority`` > 0: SCHED_FIFO for every thread so far (numpy's BLAS starts some at import)
    and, set before rclpy.init, inherited by the middleware threads it starts; where that is not
    permitted (no CAP_SYS_NICE or rtprio limit) the node warns and runs under the default
    scheduler, as ros2_control's controller manager does.
    """
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    refused = None
    if priority > 0:
        try:
            for thread in os.listdir("/proc/self/task"):
                os.sched_setscheduler(int(thread), os.SCHED_FIFO, os.sched_param(priority))
        except OSError as error:
            refused = error
    # Blocked while rclpy initializes (its middleware threads inherit the mask: only the main
    # thread takes the signals), then handled once the context is up: none is lost.
    signal.pthread_sigmask(signal.SIG_BLOCK, set(STOP_SIGNALS))
    try:
        for signum in STOP_SIGNALS:
            signal.signal(signum, STOP.handle)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, set(STOP_SIGNALS))
    if refused is not None:
        rclpy.logging.get_logger("fts_control").warning(
            f"--priority {priority}: SCHED_FIFO refused ({refused.strerror}); running under the default scheduler")


def fifo_priority() -> int:
    """The process's SCHED_FIFO priority, 0 under any other policy."""
    return os.sched_getparam(0).sched_priority if os.sched_getscheduler(0) == os.SCHED_FIFO else 0


def spin(nodes: Sequence[Node], timeout_sec: float = 0.1) -> None:
    """Run ``nodes`` (of one context) on one rclpy EventsExecutor until SIGINT/SIGTERM
    (:class:`StopRequest`) or a shutdown of the context.

    Of rclpy's public executors, the EventsExecutor (callbacks queued as the middleware signals
    them, no wait set rebuilt per wake-up) is the fastest on the graph (docs/topics.md,
    "Spinning"). It is driven by ``spin_once``: its ``spin()`` in rclpy 7.1.6 runs no callback.
    """
    context = nodes[0].context
    if not STOP.begin_spin() or not context.ok():
        return  # stopped while starting
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok() and not STOP.requested:
            executor.spin_once(timeout_sec=timeout_sec)
    except ExternalShutdownException:
        pass
    except RuntimeError as error:  # rclpy's error for publishing on a context that was shut down
        if context.ok():
            raise
        # a callback published while SIGINT/SIGTERM was shutting the context down: a normal stop
        rclpy.logging.get_logger("fts_control").debug(f"stopped during a callback: {error}")
    finally:
        executor.shutdown()


def tear_down(nodes: Sequence[Node], timeout: float = TEARDOWN_TIMEOUT) -> None:
    """destroy_node of each of ``nodes`` + rclpy shutdown, bounded by the kernel.

    rclpy's teardown can hang after SIGTERM in rcl's node destruction while holding the GIL,
    where no Python-level timeout can end it (docs/topics.md, "Stopping"). Everything the node had to deliver is out by now (published, or the recorder's file closed),
    so a teardown still running after ``timeout`` has the process's Python stacks written to its
    log and is ended by SIGALRM: exit status -SIGALRM, which bring-up reports as a forced
    teardown, not a failure.
    """
    faulthandler.dump_traceback_later(0.9 * timeout)  # where it hangs, just before the alarm
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()
    signal.setitimer(signal.ITIMER_REAL, 0)
    faulthandler.cancel_dump_traceback_later()

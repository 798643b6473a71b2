"""The node processes: their environment, start, stop (SIGTERM to the group, SIGKILL after a
grace period) and what their exit statuses mean."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from .node_commands import NodeCommand

STOP_GRACE = 5.0  # s between SIGTERM and SIGKILL
STACK_DUMP_TIME = 0.5  # s for a node that ignored SIGTERM to write its stacks before SIGKILL
CLEAN_EXITS = (0, -signal.SIGTERM)  # a node that ended by itself or stopped on SIGTERM
#: A node's own alarm ended its hung rclpy teardown (nodes.process.tear_down): everything it had
#: to deliver was out, so this is no node error, but the run reports it (teardowns_cut_short).
TEARDOWN_CUT_SHORT = -signal.SIGALRM
EXITS_WITHOUT_ERROR = (*CLEAN_EXITS, TEARDOWN_CUT_SHORT)
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def default_domain_id() -> int:
    """A domain id in 1..100 derived from the pid, so concurrent runs do not hear each other."""
    return os.getpid() % 100 + 1


def graph_environment(domain_id: int, base: Mapping[str, str] | None = None, localhost: bool = True) -> dict[str, str]:
    """The environment of the children: localhost discovery (unless ``localhost`` is False: the
    arm's driver may be elsewhere), the domain, this package."""
    env = dict(os.environ if base is None else base)
    if localhost:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(PACKAGE_ROOT), env.get("PYTHONPATH")]))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


class NodeProcess:
    """One child in its own process group, its output in ``log_path``."""

    def __init__(self, command: NodeCommand, env: Mapping[str, str], log_dir: Path):
        self.command = command
        self.log_path = log_dir / f"{command.name}.log"
        self._log = open(self.log_path, "wb")
        self.process = subprocess.Popen(command.argv, env=dict(env), stdout=self._log,
                                        stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def name(self) -> str:
        return self.command.name

    def poll(self) -> int | None:
        return self.process.poll()

    def stop(self, grace: float = STOP_GRACE) -> int:
        """SIGTERM to the group, SIGKILL after ``grace`` seconds; the exit status."""
        if self.process.poll() is None:
            self.signal_group(signal.SIGTERM)
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                self.signal_group(signal.SIGUSR1)  # the node's Python stacks into its log (run_node)
                time.sleep(STACK_DUMP_TIME)
                self.signal_group(signal.SIGKILL)
                self.process.wait()
        self.signal_group(signal.SIGKILL)  # anything the node left behind in its group
        self._log.close()
        return self.process.returncode

    def signal_group(self, signum: int) -> None:
        """``signum`` to the node's process group (nothing if it is gone)."""
        try:
            os.killpg(self.process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass

    def log_tail(self, lines: int = 5) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


def start_processes(commands: Iterable[NodeCommand], env: Mapping[str, str], log_dir: Path) -> list[NodeProcess]:
    started: list[NodeProcess] = []
    try:
        for command in commands:
            started.append(NodeProcess(command, env, log_dir))
    except BaseException:
        stop_processes(started)
        raise
    return started


def stop_processes(processes: Sequence[NodeProcess]) -> dict[str, int]:
    """Stop every process (each its group, all signalled first); their exit statuses by name."""
    for process in processes:
        if process.poll() is None:
            process.signal_group(signal.SIGTERM)
    return {process.name: process.stop() for process in processes}


def exit_failures(exit_codes: Mapping[str, int]) -> list[str]:
    """The nodes that exited with an error: neither clean nor a teardown cut short."""
    return [f"{name} exited with status {code}" for name, code in exit_codes.items() if code not in EXITS_WITHOUT_ERROR]


def teardowns_cut_short(exit_codes: Mapping[str, int]) -> list[str]:
    """The nodes whose hung rclpy teardown their alarm ended (:data:`TEARDOWN_CUT_SHORT`)."""
    return [name for name, code in exit_codes.items() if code == TEARDOWN_CUT_SHORT]

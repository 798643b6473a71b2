"""Bring-up without ros2cli or launch: the four node processes, a monitor, a summary.

:func:`run_graph` starts each node as its own process (own process group) with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a private ``ROS_DOMAIN_ID``, listens to the graph
in-process with :class:`GraphMonitor`, waits until every node reports, runs until the plant has
done ``duration / control_period`` steps, stops the processes with SIGTERM to their groups
(SIGKILL after a grace period) and returns a :class:`GraphRun`. :func:`summarize` turns it into
the keys of ``fts-control simulate --json`` plus per-node rates and the state->command latency.

With ``record`` the recorder node runs beside the graph and writes the run to MCAP.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import yaml

from ..core.parameters import SystemConfig
from ..nodes.executables import ARM_NODES, COMBINED_NODES, CONTROL_NODES
from ..wire.codecs import JointStateCodec, MessageError, StampedArrayCodec
from ..wire.topics import (
    COMMAND_STAMPED, CONTROLLER_STATE, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, JOINT_STATES, MODES, STATUS, listener_qos,
)
from ..simulation.loop import TRACE_NAMES, Trace
from ..analysis.benchmark_verdict import TRACKING_FROM
from ..analysis.metrics import tracking_error_after
from ..process_cpu import CpuSample, CpuSampler
from ..analysis.summary import format_bounds, run_summary

#: The graph's nodes besides the arm, and the arms bring-up can start (``--plant``): the
#: package's simulated plant, the MuJoCo arm, or none (a driver already publishes /joint_states).
PLANTS = {**ARM_NODES, "none": None}
START_TIMEOUT = 120.0  # s for every node to report (a first start compiles the numba kernels)
STALL_TIMEOUT = 10.0  # s without progress of the plant before the run is declared stalled
STOP_GRACE = 5.0  # s between SIGTERM and SIGKILL
TEARDOWN_CUT_SHORT = -signal.SIGALRM  # a node's own alarm ended its hung rclpy teardown (nodes.process.tear_down)
CLEAN_EXITS = (0, -signal.SIGTERM, TEARDOWN_CUT_SHORT)  # exit statuses of a node that stopped cleanly
STACK_DUMP_TIME = 0.5  # s for a node that ignored SIGTERM to write its stacks before SIGKILL
DRAIN_TIME = 1.0  # s to collect the last statuses after the plant is done
DRAIN_TIMEOUT = 30.0  # s the monitor may take to receive every sample of a finished run (loaded host)
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


class BringupError(RuntimeError):
    """The graph could not be run: a node died, did not start or stalled; the text says which."""


@dataclass(frozen=True)
class NodeCommand:
    """One process to start: a name for the logs, its argv, whether it subscribes to
    /joint_states beside the graph (then the plant waits for it before step 0), and the graph
    nodes whose status bring-up waits for."""

    name: str
    argv: tuple[str, ...]
    listens: bool = False
    reports: tuple[str, ...] = ()


def control_executables(combined: bool = False) -> tuple[str, ...]:
    """The executables that run CONTROL_NODES: one each, or with ``combined`` observer and
    controller in one process (observer_controller_node)."""
    if not combined:
        return CONTROL_NODES
    (executable, together), = COMBINED_NODES.items()
    return (*(name for name in CONTROL_NODES if name not in together), executable)


def state_listeners(mode: str, listeners: int = 0) -> int:
    """Subscribers of /joint_states the plant waits for before step 0: observer and controller,
    in realtime the trajectory node (it starts the scenario at the first state), and
    ``listeners`` beside the graph (the monitor, a recorder)."""
    return 2 + (mode == "realtime") + listeners


def node_command(name: str, mode: str, params_file: str | Path, listeners: int = 0, priority: int = 0,
                 namespace: str = "") -> NodeCommand:
    """``python -m fts_control.nodes.<name> --mode M --ros-args --params-file F``.

    ``listeners``: processes beside the graph that subscribe to /joint_states (the monitor, a
    recorder); the plant starts only when all of them and the graph's own listeners are there
    (:func:`state_listeners`). ``priority``: the nodes' SCHED_FIFO priority (0: the default
    scheduler).
    """
    argv = [sys.executable, "-m", f"fts_control.nodes.{name}", "--mode", mode]
    if priority:
        argv += ["--priority", str(priority)]
    if name == "plant_node":
        argv += ["--subscribers", str(state_listeners(mode, listeners))]
    return NodeCommand(name, (*argv, "--ros-args", "--params-file", str(params_file), *namespace_arguments(namespace)),
                       reports=COMBINED_NODES.get(name, (name,)))


def namespace_arguments(namespace: str) -> tuple[str, ...]:
    """``-r __ns:=NS`` (every topic of the graph is relative, so it moves with the node)."""
    return ("-r", f"__ns:={namespace}") if namespace else ()


def recorder_command(path: str | Path, mode: str, params_file: str | Path, namespace: str = "") -> NodeCommand:
    """The recorder node for ``--record PATH``, started beside the graph (the plant waits for
    its /joint_states subscription before step 0)."""
    argv = (sys.executable, "-m", "fts_control.nodes.recorder_node", "--output", str(path), "--mode", mode,
            "--ros-args", "--params-file", str(params_file), *namespace_arguments(namespace))
    return NodeCommand("recorder_node", argv, listens=True)


def foxglove_command(port: int, mode: str, params_file: str | Path, namespace: str = "") -> NodeCommand:
    """foxglove_node for ``--foxglove``: the graph live on ws://127.0.0.1:PORT (it subscribes to
    /joint_states, so the plant counts it among its listeners)."""
    argv = (sys.executable, "-m", "fts_control.nodes.foxglove_node", "--port", str(port), "--mode", mode,
            "--ros-args", "--params-file", str(params_file), *namespace_arguments(namespace))
    return NodeCommand("foxglove_node", argv, listens=True)


def write_parameter_file(config: SystemConfig, path: str | Path) -> Path:
    """Every parameter of ``config`` as a ROS 2 params file for all nodes (``/**``): the nodes
    then build exactly the configuration the monitor and the summary use."""
    path = Path(path)
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(config.values)}}, sort_keys=False))
    return path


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
            self._signal(signal.SIGTERM)
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGUSR1)  # the node's Python stacks into its log (run_node)
                time.sleep(STACK_DUMP_TIME)
                self._signal(signal.SIGKILL)
                self.process.wait()
        self._signal(signal.SIGKILL)  # anything the node left behind in its group
        self._log.close()
        return self.process.returncode

    def _signal(self, signum: int) -> None:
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
    """Stop every process (each its group); their exit statuses by name."""
    for process in processes:
        if process.poll() is None:
            process._signal(signal.SIGTERM)
    return {process.name: process.stop() for process in processes}


class GraphMonitor:
    """An in-process rclpy listener of the graph: per-step arrays and each node's newest status.

    Arrays have ``steps + 1`` rows (state k = steps is the final one) and are NaN where no sample
    arrived. ``trace=False`` listens to the status only (for benchmarks). It subscribes to
    /joint_states last, once its other subscriptions are matched to their publishers: the plant
    (started with one more ``--subscribers``) does not start before its /joint_states writer is
    matched to every listener, so the monitor hears every step.
    """

    def __init__(self, config: SystemConfig, domain_id: int, trace: bool = True, namespace: str = ""):
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor

        from ..nodes.ros_interfaces import message_type, qos_profile

        self.config = config
        self.state_codec = JointStateCodec(config.joint_names, config.control_period)
        rows, n = config.steps + 1, len(config.joint_names)
        self.position, self.velocity, self.effort, self.desired_position, self.command, \
            self.disturbance_estimate = (np.full((rows, n), np.nan) for _ in range(6))
        self.safe = np.zeros(rows, dtype=bool)
        self.statuses: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        self._context = Context()
        rclpy.init(context=self._context, domain_id=domain_id)
        self._node = rclpy.create_node("fts_control_bringup_monitor", context=self._context, namespace=namespace or None)
        self._node.create_subscription(message_type(STATUS), STATUS.local, self._on_status, qos_profile(STATUS.qos))
        self.trace = trace
        self._state_subscription = None
        self._inputs = [] if not trace else [
            self._node.create_subscription(message_type(topic), topic.local, self._wrap(topic, handler), qos_profile(listener_qos(topic)),
                                           raw=True)
            for topic, handler in ((DESIRED_TRAJECTORY, self._on_trajectory),
                                   (DISTURBANCE_ESTIMATE, self._on_estimate),
                                   (COMMAND_STAMPED, self._on_command))]
        self._executor = EventsExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, name="graph-monitor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self._context.ok():
            self._executor.spin_once(timeout_sec=0.05)
            if self.trace and self._state_subscription is None and self._hears_graph():
                from ..nodes.ros_interfaces import message_type, qos_profile

                self._state_subscription = self._node.create_subscription(
                    message_type(JOINT_STATES), JOINT_STATES.local, self._on_state, qos_profile(listener_qos(JOINT_STATES)), raw=True)

    def missing_samples(self, steps: int) -> int:
        """Steps among 0..steps-1 with any traced topic not yet received."""
        with self._lock:
            columns = (self.position[:steps], self.velocity[:steps], self.effort[1:steps + 1],
                       self.desired_position[:steps], self.disturbance_estimate[:steps], self.command[:steps])
            received = np.all([np.all(np.isfinite(column), axis=1) for column in columns], axis=0)
        return int(steps - received.sum())

    def _hears_graph(self) -> bool:
        """Every traced topic's subscription is matched to its publisher (by the middleware)."""
        return all(subscription.get_publisher_count() >= 1 for subscription in self._inputs)

    @property
    def listeners(self) -> int:
        """Subscriptions to /joint_states this monitor adds to the graph."""
        return 1 if self.trace else 0

    def close(self) -> None:
        """Stop listening (its arrays and statuses stay); a second call does nothing."""
        if not self._running:
            return
        self._running = False
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self._node.destroy_node()
        self._context.try_shutdown()

    # ---- callbacks -------------------------------------------------------------------------
    def _row(self, step: int) -> int | None:
        return step if 0 <= step < self.position.shape[0] else None

    def _on_status(self, message) -> None:
        status = json.loads(message.data)
        with self._lock:
            self.statuses[status.get("node", "?")] = status

    def _on_state(self, raw: bytes) -> None:
        try:
            sample = self.state_codec.decode(raw)
        except MessageError:
            return
        row = self._row(sample.step)
        if row is not None:
            self.position[row], self.velocity[row], self.effort[row] = sample.position, sample.velocity, sample.effort

    def _wrap(self, topic, handler):
        decode_steps = StampedArrayCodec(topic, self.config.joint_names, self.config.control_period).decode_steps

        def receive(raw: bytes) -> None:
            try:
                samples = decode_steps(raw)  # one step, or a block of the trajectory
            except MessageError:
                return
            for sample in samples:
                row = self._row(sample.step)
                if row is not None:
                    handler(row, sample)
        return receive

    def _on_trajectory(self, row: int, sample) -> None:
        self.desired_position[row] = sample["q_d"]

    def _on_estimate(self, row: int, sample) -> None:
        self.disturbance_estimate[row] = sample["d_hat"]

    def _on_command(self, row: int, sample) -> None:
        safe = bool(sample["safe"][0])
        if not safe or np.isnan(self.command[row, 0]):
            self.command[row] = sample["command"]
        self.safe[row] |= safe

    # ---- queries ---------------------------------------------------------------------------
    def status(self, node: str) -> dict[str, Any] | None:
        with self._lock:
            return self.statuses.get(node)

    def all_reported(self, names: Iterable[str]) -> bool:
        with self._lock:
            return all(name in self.statuses for name in names)


@dataclass
class GraphRun:
    """What one bring-up produced."""

    config: SystemConfig
    mode: str
    plant: str
    monitor: GraphMonitor
    statuses: dict[str, dict[str, Any]]
    exit_codes: dict[str, int]
    wall_time_s: float
    log_dir: Path
    recording: Path | None = None
    forced_teardowns: list[str] = field(default_factory=list)  # nodes whose rclpy teardown hung
    failures: list[str] = field(default_factory=list)
    cpu_samples: list[CpuSample] = field(default_factory=list)  # with sample_cpu: every process's CPU

    @property
    def ok(self) -> bool:
        return not self.failures


def _check_alive(processes: Sequence[NodeProcess]) -> None:
    for process in processes:
        code = process.poll()
        if code is not None:
            raise BringupError(f"{process.name} exited with status {code} before the run ended "
                               f"(log {process.log_path}):\n{process.log_tail()}")


def _wait_started(monitor: GraphMonitor, processes: Sequence[NodeProcess], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    names = [name for process in processes for name in process.command.reports]
    while not monitor.all_reported(names):
        _check_alive(processes)
        if time.monotonic() > deadline:
            missing = [name for name in names if monitor.status(name) is None]
            raise BringupError(f"no status from {missing} within {timeout:.0f} s")
        time.sleep(0.05)


def _wait_duration(processes: Sequence[NodeProcess], duration: float) -> None:
    """An arm that is not the package's plant runs until stopped: ``duration`` of wall time."""
    deadline = time.monotonic() + duration
    while time.monotonic() < deadline:
        _check_alive(processes)
        time.sleep(0.05)


def _wait_done(monitor: GraphMonitor, processes: Sequence[NodeProcess], mode: str, config: SystemConfig) -> None:
    progress, last_change = -2, time.monotonic()
    while True:
        _check_alive(processes)
        plant = monitor.status("plant_node") or {}
        if plant.get("done"):
            return
        if plant.get("step", -1) != progress:
            progress, last_change = plant.get("step", -1), time.monotonic()
        elif time.monotonic() - last_change > STALL_TIMEOUT:
            raise BringupError(f"the graph stalled at step {progress} of {config.steps} ({mode}): "
                               f"no progress for {STALL_TIMEOUT:.0f} s")
        time.sleep(0.05)


def _wait_drained(monitor: GraphMonitor, steps: int, timeout: float) -> None:
    """Wait until the monitor holds every sample of steps 0..steps-1 (it lags on a loaded host);
    what is still missing after ``timeout`` is reported by the summary's ``samples_missing``."""
    deadline = time.monotonic() + timeout
    while monitor.trace and monitor.missing_samples(steps) and time.monotonic() < deadline:
        time.sleep(0.05)


def _wait_recorded(monitor: GraphMonitor, timeout: float) -> None:
    """Wait until the recorder has written every state and every /controller/state block the
    controller had published by now: its count of /joint_states is the same in two of its
    statuses in a row (the arm, stopped, publishes no more) and its count of blocks reaches the
    controller's newest ``state_blocks``. On a busy host a recorder under the default scheduler
    lags the nodes by seconds, and SIGTERM closes its file at once; a recorder that has not
    caught up by ``timeout`` is stopped as it is."""
    deadline = time.monotonic() + timeout
    blocks = (monitor.status("controller_node") or {}).get("counters", {}).get("state_blocks", 0)
    previous: tuple[int, int] | None = None  # (status number, states written) of its previous status
    while time.monotonic() < deadline:
        status = monitor.status("recorder_node") or {}
        written = status.get("written", {})
        current = (status.get("statuses", 0), written.get(JOINT_STATES.name, 0))
        if current[0] and current != previous:  # a new status
            if previous is not None and current[1] == previous[1] and written.get(CONTROLLER_STATE.name, 0) >= blocks:
                return
            previous = current
        time.sleep(0.05)


def run_graph(config: SystemConfig, mode: str = "lockstep", domain_id: int | None = None,
              record: str | Path | None = None, trace: bool | None = None, log_dir: str | Path | None = None,
              start_timeout: float = START_TIMEOUT, priority: int = 0, plant: str = "sim",
              namespace: str = "", foxglove_port: int | None = None, arm_priority: int | None = None,
              sample_cpu: bool = False, combined_control: bool = False) -> GraphRun:
    """Start the graph (and, with ``record``, the recorder) on ``config`` with the arm ``plant``
    (:data:`PLANTS`), run ``config.steps`` steps of the package's plant or ``duration`` seconds
    of any other arm, stop it; ``namespace`` (e.g. ``/arm1``) puts every node and topic in it.
    ``priority``: the nodes' SCHED_FIFO priority (0: normal scheduling); ``arm_priority``, the
    arm's, if it differs (default: ``priority``). ``combined_control``: the observer and the
    controller as two nodes of one process (:func:`control_executables`).
    ``trace`` (default: in lockstep only): the monitor takes every
    sample; in realtime it would load the loop it measures, so it listens to the statuses and
    the recording holds the run. ``sample_cpu`` (with an arm): every process's CPU time from
    the moment all have reported to the end of the run, at each status of the arm
    (:class:`~fts_control.process_cpu.CpuSampler`; ``GraphRun.cpu_samples``). Raises
    BringupError on failure (processes are stopped either way, also on KeyboardInterrupt)."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r} is not one of {MODES}")
    if plant not in PLANTS:
        raise ValueError(f"plant {plant!r} is not one of {list(PLANTS)}")
    if mode == "lockstep" and plant != "sim":
        raise BringupError(f"lockstep runs the package's own plant only (--plant sim), not {plant!r}")
    trace = mode == "lockstep" if trace is None else trace
    domain_id = default_domain_id() if domain_id is None else domain_id
    env = graph_environment(domain_id, localhost=plant != "none")
    if plant != "none":
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # for the in-process monitor
    log_path = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="fts_control_bringup_"))
    log_path.mkdir(parents=True, exist_ok=True)
    params_file = write_parameter_file(config, log_path / "parameters.yaml")
    monitor = GraphMonitor(config, domain_id, trace=trace, namespace=namespace)
    if record is None and not trace:
        record = log_path / "run.mcap"  # the run's samples, when the monitor does not take them
    extra = [recorder_command(record, mode, params_file, namespace)] if record is not None else []
    if foxglove_port is not None:
        extra.append(foxglove_command(foxglove_port, mode, params_file, namespace))
    listeners = monitor.listeners + sum(command.listens for command in extra)
    control = [node_command(name, mode, params_file, listeners, priority, namespace)
               for name in control_executables(combined_control)] + extra
    arm_priority = priority if arm_priority is None else arm_priority
    arm = [node_command(PLANTS[plant], mode, params_file, listeners, arm_priority, namespace)] if PLANTS[plant] else []
    processes: list[NodeProcess] = []
    sampler: CpuSampler | None = None
    started = time.monotonic()
    try:
        if plant == "sim":  # the package's plant waits for its listeners before step 0
            processes = start_processes(arm + control, env, log_path)
        else:  # another arm runs from its start: start it once the controller is up
            processes = start_processes(control, env, log_path)
            _wait_started(monitor, processes, start_timeout)
            processes += start_processes(arm, env, log_path)
        _wait_started(monitor, processes, start_timeout)
        if sample_cpu and PLANTS[plant]:
            sampler = CpuSampler({process.name: process.process.pid for process in processes},
                                 lambda: (monitor.status(PLANTS[plant]) or {}).get("outputs")).start()
        if plant == "sim":
            _wait_done(monitor, processes, mode, config)
        else:
            _wait_duration(processes, config.values["duration"])
        if sampler is not None:
            sampler.stop()
        if plant != "sim":
            # the arm first, as a driver that stops: the graph still answers its last states
            stop_processes(processes[len(control):])
        time.sleep(DRAIN_TIME)
        _wait_drained(monitor, config.steps, DRAIN_TIMEOUT)
        if record is not None:
            _wait_recorded(monitor, DRAIN_TIMEOUT)
        _check_alive(processes if plant == "sim" else processes[:len(control)])
    except BaseException:
        if sampler is not None:
            sampler.stop()
        stop_processes(processes)
        monitor.close()
        raise
    exit_codes = stop_processes(processes)
    monitor.close()  # a listener left in the domain would count as one of the next plant's listeners
    with monitor._lock:
        statuses = {name: dict(status) for name, status in monitor.statuses.items()}
    run = GraphRun(config, mode, plant, monitor, statuses, exit_codes, time.monotonic() - started, log_path,
                   None if record is None else Path(record), [name for name, code in exit_codes.items() if code == TEARDOWN_CUT_SHORT])
    run.failures = _failures(run)
    run.cpu_samples = sampler.samples if sampler is not None else []
    return run


def _failures(run: GraphRun) -> list[str]:
    """A node that exited with an error, or (realtime) fell behind."""
    failures = [f"{name} exited with status {code}" for name, code in run.exit_codes.items()
                if code not in CLEAN_EXITS]
    return failures


def monitored_trace(run: GraphRun) -> Trace:
    """The monitor's samples as a simulation Trace (complete steps only; what the graph does
    not publish, such as the true disturbance, is NaN)."""
    config, monitor = run.config, run.monitor
    steps = config.steps
    applied = monitor.effort[1:steps + 1]  # effort of state k+1 = torque held over [t_k, t_{k+1}]
    columns = {"position": monitor.position[:steps], "velocity": monitor.velocity[:steps],
               "desired_position": monitor.desired_position[:steps], "applied_torque": applied,
               "disturbance_estimate": monitor.disturbance_estimate[:steps]}
    complete = np.all([np.all(np.isfinite(column), axis=1) for column in columns.values()], axis=0)
    unknown = np.full((int(complete.sum()), len(config.joint_names)), np.nan)
    values = {name: unknown for name in TRACE_NAMES}
    values.update({name: column[complete] for name, column in columns.items()})
    return Trace(time=np.arange(steps)[complete] * config.control_period, **values)


def summarize(run: GraphRun) -> dict[str, Any]:
    """The summary of ``fts-control simulate --json`` (:func:`run_summary`) plus the graph's figures."""
    from ..recording.errors import LogError
    from ..recording.run_log import load_run

    config, monitor = run.config, run.monitor
    trace, safe_episodes, recorded_per_state = monitored_trace(run), None, None
    if not monitor.trace and run.recording is not None:
        try:
            recorded = load_run(run.recording)
            trace, safe_episodes = recorded.trace, recorded.safe_episodes
            recorded_per_state = recorded.commands_per_state() if run.mode == "realtime" else None
        except LogError as error:
            run.failures.append(f"the run's recording holds no complete state: {error}")
    names = [name for name in (PLANTS[run.plant], *CONTROL_NODES) if name]
    plant = run.statuses.get(PLANTS[run.plant] or "", {})
    controller = run.statuses.get("controller_node", {}).get("counters", {})
    arm_states = plant.get("states_published", plant.get("step", 0))
    result = run_summary(trace, config) if trace.time.size else {"settling_time_s": None, "metrics": None,
                                                                  "max_abs_applied_torque": None,
                                                                  "tau_max": config.torque_limit.tolist(),
                                                                  "parameters": config.values}
    result.update({
        "mode": run.mode,
        "plant": run.plant,
        "recording": None if run.recording is None else str(run.recording),
        "safe_episodes": safe_episodes,
        # realtime, recorded: from the recording (RecordedRun.commands_per_state); else the
        # controller's computed commands per state the arm published, from their last statuses
        "commands_per_state": recorded_per_state if recorded_per_state is not None else (
            controller.get("controlled", 0) / arm_states if arm_states else None),
        "error_after_1s_rad": tracking_error_after(trace.time, trace.error, TRACKING_FROM) if trace.time.size else None,
        "steps": int(plant.get("step", 0)),
        "steps_target": config.steps,
        "samples_missing": int(config.steps - trace.time.size) if monitor.trace else None,  # None: not traced
        "wall_time_s": run.wall_time_s,
        "steps_per_s": plant.get("steps_per_s", 0.0),
        "rate_hz": {name: run.statuses.get(name, {}).get("rate_hz", 0.0) for name in names},
        "latency_ms": plant.get("latency_ms", {}),
        "safe_commands": int(monitor.safe[:config.steps].sum()) if monitor.trace else controller.get("safe_commands", 0),
        "counters": {name: run.statuses.get(name, {}).get("counters", {}) for name in names},
        "fifo_priority": {name: run.statuses.get(name, {}).get("fifo_priority", 0) for name in names},
        "late_commands": plant.get("counters", {}).get("late_commands"),
        "exit_codes": run.exit_codes,
        "forced_teardowns": run.forced_teardowns,
        "failures": run.failures,
        "logs": str(run.log_dir),
    })
    return result


def _joint_list(values: Sequence[float | None] | None, unit: str, none: str = "never") -> str:
    if values is None:
        return "n/a"
    return ", ".join(none if v is None else f"{v:.4g}{unit}" for v in values)


def format_summary(summary: Mapping[str, Any]) -> str:
    """One screen of text."""
    latency = summary["latency_ms"] or {}
    lines = [
        f"fts_control graph, {summary['mode']} mode: " + (
            f"{summary['steps']} of {summary['steps_target']} steps in {summary['wall_time_s']:.1f} s wall "
            f"({summary['steps_per_s']:.0f} steps/s), " if summary["mode"] == "lockstep" else
            f"{summary['steps']} arm states in {summary['wall_time_s']:.1f} s wall (start-up included), ")
        + ("the monitor traced statuses only" if summary["samples_missing"] is None
           else f"{summary['samples_missing']} samples missing at the monitor"),
        "rates [Hz]: " + ", ".join(f"{name} {rate:.1f}" for name, rate in summary["rate_hz"].items()),
        "state->command latency [ms]: " + (
            f"p50 {latency['p50']:.3f}, p90 {latency['p90']:.3f}, p99 {latency['p99']:.3f}, max {latency['max']:.3f} "
            f"({latency['count']} steps)" if latency.get("count") else "n/a"),
        f"settling time: {_joint_list(summary['settling_time_s'], ' s')}",
    ]
    if summary.get("theory_bounds_s"):
        lines.append(format_bounds(summary))
    if summary["metrics"]:
        for name, values in summary["metrics"].items():
            lines.append(f"  {name:5s} {_joint_list(values, '')}")
    lines.append(f"max |applied torque| [N m]: {_joint_list(summary['max_abs_applied_torque'], '')} "
                 f"(tau_max {_joint_list(summary['tau_max'], '', none='inf')})")
    episodes = summary.get("safe_episodes")
    lines.append(f"safe commands: {summary['safe_commands']}" + (
        "" if summary["plant"] == "sim" else
        f" (the arm is stopped first and the controller holds it until it stops too; safe episodes while "
        f"the arm ran, from the recording: {'n/a' if episodes is None else episodes})"))
    fifo = {name: priority for name, priority in summary["fifo_priority"].items() if priority}
    lines.append("scheduler: " + (", ".join(f"{name} SCHED_FIFO {priority}" for name, priority in fifo.items())
                                  + ", the others normal" if fifo else "normal for every node"))
    for name, counters in summary["counters"].items():
        interesting = {k: v for k, v in counters.items() if v}
        if interesting:
            lines.append(f"  {name}: {interesting}")
    if summary["forced_teardowns"]:
        lines.append(f"rclpy teardown hung and was cut short after the run: {', '.join(summary['forced_teardowns'])}")
    lines.append(f"logs: {summary['logs']}")
    lines += [f"FAILED: {failure}" for failure in summary["failures"]] or ["OK"]
    return "\n".join(lines)

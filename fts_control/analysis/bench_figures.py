"""The benchmark's measurements beside the compiled loop's (:mod:`.bench_loop`): Monte Carlo runs
per second, a URDF arm's loop, lockstep steps per second, the controller's goal parser and the
recorder, each against a baseline measured in the same process in the same minute.

rclpy, the message packages and Pinocchio are imported only by the functions that need them.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
import timeit
from collections import Counter
from pathlib import Path

from ..config_files import config_directory
from ..core.parameters import SystemConfig, build, load_parameter_file
from ..simulation.loop import compiled_outcome, simulate, simulate_stepwise
from .montecarlo import run_montecarlo
from .montecarlo_backends import available_cores
from .montecarlo_sampling import check_runs
from .montecarlo_spec import load_spec

GOAL_JOINTS = ("joint1", "joint2")
GOAL_POINTS = 201  # trajectory_node's goal: 201 quintic points every 0.5 s
RECORDED_TOPICS = 8  # the graph's: four JointState, four Float64MultiArray
#: The Pinocchio functions a URDF arm's loop calls (fts_control.core.urdf_model), by name.
PINOCCHIO_CALLS = ("crba", "computeCoriolisMatrix", "computeGeneralizedGravity", "nonLinearEffects", "aba")


def montecarlo_speed(runs: int, duration: float = 10.0, seed: int = 1, baseline_runs: int | None = None,
                     workers: int | None = None) -> dict:
    """``fts-control montecarlo``'s runs (the default spec, ``workers`` or the cores available)
    per second of wall time, against the runs per second of one thread running the same runs'
    compiled loops back to back (the first ``baseline_runs``), measured right after: the ratio is
    what the workers and the Monte Carlo machinery make of the loop (the workers' count at best)."""
    workers = available_cores() if workers is None else workers
    spec = load_spec(None).with_overrides(duration=duration, settle_within=None)
    start = time.perf_counter()
    run_montecarlo(spec, seed, runs, workers=workers)
    wall = time.perf_counter() - start
    baseline_runs = min(runs, baseline_runs or runs)
    configs = [config for _, config in check_runs(spec, seed, baseline_runs)]
    start = time.perf_counter()
    for config in configs:
        compiled_outcome(config)
    loops = time.perf_counter() - start
    return {"runs": runs, "duration_s": duration, "workers": workers, "wall_s": wall, "runs_per_s": runs / wall,
            "loop_runs_per_s": baseline_runs / loops, "baseline_runs": baseline_runs,
            "ratio": (runs / wall) / (baseline_runs / loops)}


def pinocchio_calls_per_period(config: SystemConfig) -> dict[str, int]:
    """How many times a period of ``simulate(config)`` (a URDF arm's loop,
    :mod:`fts_control.simulation.urdf_loop`) calls each of :data:`PINOCCHIO_CALLS`, counted over a
    run of ``config`` by wrapping them in ``pinocchio``."""
    import pinocchio

    counts: Counter[str] = Counter()
    originals = {name: getattr(pinocchio, name) for name in PINOCCHIO_CALLS}

    def counted(name, original):
        def call(*args):
            counts[name] += 1
            return original(*args)
        return call

    try:
        for name, original in originals.items():
            setattr(pinocchio, name, counted(name, original))
        simulate(config)
    finally:
        for name, original in originals.items():
            setattr(pinocchio, name, original)
    return {name: round(counts[name] / config.steps) for name in PINOCCHIO_CALLS if counts[name]}


def pinocchio_loop(config: SystemConfig, calls: dict[str, int]) -> None:
    """``config.steps`` periods of Pinocchio alone: each period the calls of ``calls`` on the
    nominal arm at the initial state, nothing else."""
    import pinocchio

    model, data = config.arm.model, config.arm.data
    q, dq = config.initial_position.copy(), config.initial_velocity.copy()
    torque = config.arm.gravity_torque(q)
    plan = [(getattr(pinocchio, name), count, name == "aba", name in ("computeCoriolisMatrix", "nonLinearEffects"))
            for name, count in calls.items()]
    for _ in range(config.steps):
        for function, count, with_torque, with_velocity in plan:
            for _ in range(count):
                if with_torque:
                    function(model, data, q, dq, torque)
                elif with_velocity:
                    function(model, data, q, dq)
                else:
                    function(model, data, q)


def urdf_speed(arm: str, duration: float, rounds: int) -> dict:
    """``simulate`` of config/``arm``.yaml (its loop: Pinocchio and compiled kernels) in µs
    per period, against :func:`pinocchio_loop` with the same calls per period
    (:func:`pinocchio_calls_per_period`), interleaved rounds, medians; ratio Pinocchio / simulate
    (1: the loop costs no more than its dynamics calls)."""
    config = build(load_parameter_file(config_directory() / f"{arm}.yaml") | {"duration": duration})
    calls = pinocchio_calls_per_period(build({**config.values, "duration": 20 * config.control_period}))
    simulate(config)  # the loop's kernels loaded
    loop, alone = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        simulate(config)
        loop.append((time.perf_counter() - start) / config.steps * 1e6)
        start = time.perf_counter()
        pinocchio_loop(config, calls)
        alone.append((time.perf_counter() - start) / config.steps * 1e6)
    return {"arm": arm, "joints": len(config.joint_names), "duration_s": duration, "calls_per_period": calls,
            "simulate_us": statistics.median(loop), "pinocchio_us": statistics.median(alone),
            "ratio": statistics.median([a / b for a, b in zip(alone, loop)]), "rounds": rounds}


def lockstep_speed(duration: float) -> dict:
    """The node graph in lockstep (``fts-control bench-graph``'s lockstep run: the package's plant
    in simulation time) in steps per second, against the same components stepped in this process
    without ROS (``simulate_stepwise``: one Python call per component and period), right after."""
    from ..bringup.processes import default_domain_id
    from ..bringup.run import run_graph
    from ..bringup.node_commands import PLANTS

    config = build({"duration": duration})
    result = run_graph(config, "lockstep", default_domain_id(), trace=False, plant="sim")
    steps_per_s = result.statuses.get(PLANTS["sim"], {}).get("steps_per_s")
    simulate_stepwise(config, steps=10)  # the components' kernels loaded before the clock starts
    start = time.perf_counter()
    simulate_stepwise(config)
    stepwise = config.steps / (time.perf_counter() - start)
    return {"duration_s": duration, "steps_per_s": steps_per_s, "stepwise_steps_per_s": stepwise,
            "ratio": None if steps_per_s is None else steps_per_s / stepwise, "failures": result.failures}


def goal_paths() -> dict:
    """The controller's goal of :data:`GOAL_POINTS` points to a JointTrajectoryGoal, both ways:
    ``parser``, read from its bytes (``wire.cdr``); ``rclpy``, through rclpy's deserialization to
    a message object."""
    from builtin_interfaces.msg import Duration
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from ..logic.joint_trajectory import JointTrajectoryGoal
    from ..wire.cdr import read_joint_trajectory

    message = JointTrajectory(joint_names=list(GOAL_JOINTS), points=[
        JointTrajectoryPoint(positions=[1.0 + 1e-3 * i, 2.0], velocities=[0.1, 0.0], accelerations=[0.0, 0.0],
                             time_from_start=Duration(sec=0, nanosec=10_000_000 * i)) for i in range(GOAL_POINTS)])
    raw = serialize_message(message)
    now_ns = 1_797_580_000_000_000_000
    return {
        "parser": lambda: JointTrajectoryGoal.from_arrays(read_joint_trajectory(raw), GOAL_JOINTS, now_ns,
                                                          allow_nonzero_velocity_at_end=True),
        "rclpy": lambda: JointTrajectoryGoal.from_message(deserialize_message(raw, JointTrajectory), GOAL_JOINTS,
                                                          now_ns, allow_nonzero_velocity_at_end=True),
    }


def per_call_us(function, number: int, repeat: int = 5) -> float:
    """Median over ``repeat`` of the µs per call of ``number`` calls."""
    return statistics.median(timeit.repeat(function, number=number, repeat=repeat)) / number * 1e6


def goal_speed(rounds: int = 5, number: int = 50) -> dict:
    """µs per goal of both :func:`goal_paths`, interleaved rounds, medians; ratio rclpy / parser,
    the median of the rounds' ratios."""
    paths = goal_paths()
    samples: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(rounds):
        for name, path in paths.items():
            samples[name].append(per_call_us(path, number, repeat=1))
    ratios = [rclpy / parser for parser, rclpy in zip(samples["parser"], samples["rclpy"])]
    return {"points": GOAL_POINTS, "parser_us": statistics.median(samples["parser"]),
            "rclpy_us": statistics.median(samples["rclpy"]), "ratio": statistics.median(ratios), "rounds": rounds}


def recorded_rounds(messages: int) -> list[list[tuple[str, str, bytes]]]:
    """:data:`RECORDED_TOPICS` topics like the graph's, with values that change every message as a
    run's do: one list of serialized messages per 1 ms round."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rounds = []
    for k in range(messages // RECORDED_TOPICS):
        t = k * 0.001
        state = JointState(name=["joint_1", "joint_2"], position=[math.sin(t), math.cos(t)],
                           velocity=[math.cos(t), -math.sin(t)], effort=[10.0 * math.sin(3 * t), 5.0 * math.cos(2 * t)])
        vector = Float64MultiArray(data=[float(k), t, math.sin(t), math.cos(t)])
        rounds.append([(f"/state_{i}", "sensor_msgs/msg/JointState", serialize_message(state)) for i in range(4)]
                      + [(f"/vector_{i}", "std_msgs/msg/Float64MultiArray", serialize_message(vector)) for i in range(4)])
    return rounds


def record(path: Path, compression: str, rounds) -> tuple[float, int]:
    """Write ``rounds`` with :class:`~fts_control.recording.McapRecorder`: (messages/s on the wall
    clock, bytes per message)."""
    from ..recording import McapRecorder

    with McapRecorder(path, compression=compression) as recorder:
        for name, type_name, _ in rounds[0]:
            recorder.add_topic(name, type_name)
        start = time.perf_counter()
        for k, messages in enumerate(rounds):
            for name, _, data in messages:
                recorder.write(name, data, k * 1_000_000, k * 1_000_000)
        elapsed = time.perf_counter() - start
    count = len(rounds[0]) * len(rounds)
    return count / elapsed, path.stat().st_size // count


def _record_plain(path: Path, compression: str, rounds) -> float:
    """The same messages through mcap's own Writer alone, with the recorder's chunk size and
    compression, to a plain file: messages/s."""
    from mcap.writer import Writer

    from ..recording.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE

    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=DEFAULT_CHUNK_SIZE, compression=COMPRESSIONS[compression])
        writer.start("ros2", "bench")
        channels = {}
        for name, type_name, _ in rounds[0]:
            schema = writer.register_schema(type_name, "ros2msg", b"")
            channels[name] = writer.register_channel(name, "cdr", schema)
        start = time.perf_counter()
        for k, messages in enumerate(rounds):
            for name, _, data in messages:
                writer.add_message(channels[name], k * 1_000_000, data, k * 1_000_000)
        elapsed = time.perf_counter() - start
        writer.finish()
    return len(rounds[0]) * len(rounds) / elapsed


def recorder_speed(messages: int, rounds: int = 3, compression: str = "zstd") -> dict:
    """McapRecorder's messages/s (``compression`` chunks, as recorder_node writes them) against
    mcap's Writer alone on the same messages, interleaved rounds, medians."""
    batches = recorded_rounds(messages)
    recorder, plain = [], []
    size = 0
    with tempfile.TemporaryDirectory() as folder:
        for index in range(rounds):
            rate, size = record(Path(folder) / f"recorder_{index}.mcap", compression, batches)
            recorder.append(rate)
            plain.append(_record_plain(Path(folder) / f"plain_{index}.mcap", compression, batches))
    return {"messages": len(batches) * RECORDED_TOPICS, "compression": compression,
            "messages_per_s": statistics.median(recorder), "writer_messages_per_s": statistics.median(plain),
            "bytes_per_message": size, "ratio": statistics.median([r / p for r, p in zip(recorder, plain)]),
            "rounds": rounds}

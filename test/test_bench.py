"""`fts-control bench`: its naive loop is the compiled loop's mathematics, its comparison marks every
ratio that moved by more than 15 %, and a deliberately slowed copy of the loop is marked. No
assertion on how fast the real loop is: timing is a benchmark's, not a test's."""

from __future__ import annotations


import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fts_control.analysis.bench_loop import naive_loop, simulate_speed
from fts_control.analysis.bench_report import Figure, compare, document, performance_page
from fts_control.commands.bench import FIGURES
from fts_control.core.parameters import build
from fts_control.simulation.loop import simulate

REPO = Path(__file__).resolve().parent.parent


def figure(name: str, ratio: float | None, value: float = 1.0) -> Figure:
    return Figure(name, f"{name} measured", value, "µs per period", 2.0 * value, f"{name} baseline", ratio, "× faster",
                  f"fts-control bench --only {name}")


def test_the_naive_loop_reaches_the_compiled_loops_state_bit_for_bit():
    q, dq = naive_loop(build({"duration": 0.5}))
    trace = simulate(build({"duration": 0.501}))  # its last sample is the state after 500 periods
    assert np.array_equal(q, trace.position[-1]) and np.array_equal(dq, trace.velocity[-1])


def test_every_ratio_that_moved_by_more_than_15_percent_is_marked_and_no_other():
    old = document([figure("simulate", 100.0), figure("montecarlo", 1.8), figure("recorder", 0.8),
                    figure("lockstep", 0.5)], quick=True)
    new = document([figure("simulate", 50.0), figure("montecarlo", 1.7), figure("recorder", 0.95),
                    figure("lockstep", None), figure("goal_parser", 4.0)], quick=True)
    lines, flagged = compare(old, new)
    assert flagged == ["simulate", "recorder"]  # -50 % and +19 %; montecarlo -6 %; lockstep and goal_parser n/a
    assert len(lines) == 1 + 5
    assert [line.split()[0] for line in lines if line.endswith("<< moved")] == ["simulate", "recorder"]


def test_a_loop_slowed_twofold_is_marked_against_the_loop():
    def slowed_copy(config):  # the loop's work done twice: half its speed
        simulate(config)
        return simulate(config)

    sizes = {"rounds": 5, "duration": 2.0, "reference_duration": 0.05}
    runs = {label: simulate_speed(**sizes, run=run) for label, run in (("loop", None), ("slowed", slowed_copy))}
    old, new = (document([figure("simulate", runs[label]["ratio"], runs[label]["simulate_us"])], quick=True)
                for label in ("loop", "slowed"))
    _, flagged = compare(old, new)
    assert flagged == ["simulate"], (runs["loop"]["ratio"], runs["slowed"]["ratio"])


def test_the_command_compares_documents_and_writes_the_performance_page(tmp_path):
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    old.write_text(json.dumps(document([figure("simulate", 100.0)], quick=True)))
    new.write_text(json.dumps(document([figure("simulate", 40.0)], quick=True)))
    page = tmp_path / "performance.md"
    result = subprocess.run([sys.executable, "-m", "fts_control.cli", "bench", "--input", str(new), "--against", str(old),
                             "--docs", str(page)], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert "<< moved" in result.stdout and "ratios moved by more than 15 %: simulate" in result.stdout
    assert page.read_text() == performance_page(json.loads(new.read_text()))
    assert "`fts-control bench --only simulate`" in page.read_text()


def test_an_unknown_figure_or_document_is_refused_naming_it(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    for args, fragment in ((["--only", "simulate,warp"], "no figure warp"), (["--input", str(bad)], str(bad))):
        result = subprocess.run([sys.executable, "-m", "fts_control.cli", "bench", *args], capture_output=True,
                                text=True, cwd=REPO)
        assert result.returncode != 0 and fragment in result.stderr, result.stderr
    assert list(FIGURES) == ["simulate", "montecarlo", "urdf_ur5", "urdf_panda", "lockstep", "goal_parser", "recorder",
                             "recorder_memory", "state_codec", "callbacks", "gc", "analyze", "nodes"]


# ---- fts-control bench --only nodes: the empty node, the swap, the figures ------------------

def test_the_figures_are_the_median_of_the_rounds_ratios_of_each_node_against_the_empty_node_in_its_place():
    from fts_control.analysis.bench_nodes import empty_process, node_floor_speed, round_order

    # CPU per state by run: as it is the controller costs 300, 200, 400 µs and the observer 150 µs;
    # the empty node in their place 100 µs each; thread groups of the controller's first round
    cpu = {(0, None): {"controller_node": 300.0, "observer_node": 150.0},
           (1, None): {"controller_node": 200.0, "observer_node": 150.0},
           (2, None): {"controller_node": 400.0, "observer_node": 150.0}}
    calls = []

    def measure(config, priority, replaced):
        index = len(calls) // 3
        calls.append(replaced)
        assert config.values["driver.rate"] == 1000.0 and config.values["duration"] == 4.0 and priority == 0
        if replaced is None:
            processes = cpu[index, None]
        else:
            processes = {empty_process(replaced): 100.0, **{name: 1.0 for name in ("controller_node", "observer_node")
                                                             if name != replaced}}
        return {"processes": {name: {"us": us, "core_share": us / 1e3, "threads": {"main": 0.75 * us, "dds.udp": 0.25 * us}}
                              for name, us in processes.items()}, "fifo_priority": {}, "failures": []}

    speed = node_floor_speed(4.0, 3, measure=measure)
    assert calls == [*round_order(0), *round_order(1), *round_order(2)]
    assert calls[:3] == [None, "controller_node", "observer_node"] and calls[3:6] == ["controller_node", "observer_node", None]
    controller, observer = speed["roles"]["controller_node"], speed["roles"]["observer_node"]
    assert controller["ratios"] == [100.0 / 300.0, 100.0 / 200.0, 100.0 / 400.0]
    assert controller["ratio"] == 100.0 / 300.0 and controller["node_over_empty"] == 3.0
    assert (controller["node_us"], controller["empty_us"], controller["rounds"]) == (300.0, 100.0, 3)
    assert controller["threads"] == {"main": {"node_us": 225.0, "empty_us": 75.0},
                                     "dds.udp": {"node_us": 75.0, "empty_us": 25.0}}
    assert observer["ratio"] == 100.0 / 150.0 and observer["node_over_empty"] == 1.5


def test_a_node_without_a_measured_pair_has_no_ratio():
    from fts_control.analysis.bench_nodes import node_floor_speed

    def measure(config, priority, replaced):
        if replaced == "observer_node":
            return {"replaced": replaced, "error": "no status from ['observer_node'] within 120 s"}
        name = "controller_node" if replaced is None else "empty_node.controller_node"
        return {"processes": {name: {"us": 50.0, "core_share": 0.05, "threads": {}}}, "fifo_priority": {}, "failures": []}

    speed = node_floor_speed(4.0, 1, measure=measure)
    assert speed["roles"]["observer_node"]["ratio"] is None and speed["roles"]["controller_node"]["ratio"] == 1.0
    assert speed["errors"] == ["no status from ['observer_node'] within 120 s"]


def test_bring_up_starts_the_substitute_under_the_replaced_nodes_name_with_the_same_scheduler():
    from fts_control.bringup.node_commands import substitute_command

    command = substitute_command("empty_node", "controller_node", "realtime", "/tmp/parameters.yaml", 40, "/arm1")
    assert command.name == "empty_node.controller_node" and command.reports == ("controller_node",)
    assert command.argv[1:] == ("-m", "fts_control.nodes.empty_node", "--replaces", "controller_node", "--mode", "realtime",
                                "--priority", "40", "--ros-args", "--params-file", "/tmp/parameters.yaml", "-r", "__ns:=/arm1")


@pytest.mark.ros
def test_the_empty_node_has_the_replaced_nodes_topics_and_answers_each_state_with_a_prebuilt_message(ros_context):
    from fts_control.core.components import SaturatedController
    from fts_control.nodes.empty_node import EmptyNode
    from fts_control.wire import codecs, topics

    config = build({"controller.state_block": 4})
    names, n = config.joint_names, len(config.joint_names)
    states = codecs.JointStateCodec(names, config.control_period)
    stamps = [1_797_580_000_123_456_789 + k * 1_000_000 for k in range(9)]
    observer, controller = (EmptyNode(role, config, context=ros_context) for role in ("observer_node", "controller_node"))
    try:
        sent: dict[str, list[bytes]] = {}
        for node in (observer, controller):
            for publisher in node.publishers:
                publisher.publish = lambda raw, topic=publisher.topic_name: sent.setdefault(topic, []).append(raw)
        assert {s.topic_name for s in observer.subscriptions} == {topics.JOINT_STATES.name}
        assert {s.topic_name for s in controller.subscriptions} == {
            topics.JOINT_STATES.name, topics.DISTURBANCE_ESTIMATE.name, topics.JOINT_TRAJECTORY.name}
        assert {p.topic_name for p in controller.publishers} >= {
            topics.EFFORT_COMMAND.name, topics.CONTROLLER_STATE.name, topics.STATUS.name, "/controller_node/controller_state"}
        for node in (observer, controller):
            on_state = next(s.callback for s in node.subscriptions if s.topic_name == topics.JOINT_STATES.name)
            for stamp in stamps:
                on_state(states.encode_at(stamp, np.ones(n), np.zeros(n), np.zeros(n)))
        estimates = [codecs.StampedArrayCodec(topics.DISTURBANCE_ESTIMATE, names, config.control_period).decode(raw)
                     for raw in sent[topics.DISTURBANCE_ESTIMATE.name]]
        assert [estimate.step for estimate in estimates] == [codecs.stamp_key(stamp) for stamp in stamps]
        assert all(np.array_equal(estimate["d_hat"], np.zeros(n)) for estimate in estimates)
        commands = [codecs.CommandCodec(names).decode(raw) for raw in sent[topics.EFFORT_COMMAND.name]]
        hold = SaturatedController(config).safe_command(config.initial_position, "gravity")  # sat(G0(q0))
        assert np.any(hold != 0.0) and len(commands) == 9 and all(np.array_equal(command, hold) for command in commands)
        blocks = [codecs.ControllerStateCodec(names, 4).decode(raw) for raw in sent[topics.CONTROLLER_STATE.name]]
        assert [keys.size for keys, _ in blocks] == [4, 4]  # a block every controller.state_block states
        assert controller.status()["counters"] == {"states": 9, "state_blocks": 2}
        assert observer.status()["node"] == "observer_node" and controller.status()["node"] == "controller_node"
    finally:
        observer.destroy_node()
        controller.destroy_node()


def test_the_empty_node_with_every_part_added_computes_and_sends_what_the_parts_say(ros_context):
    """empty_node --adds: the controller's stand-in decodes, controls and encodes each state, adds
    its rows to the diagnostics, and has the action server and the timers; unknown parts are refused."""
    from fts_control.core.parameters import ParameterError
    from fts_control.nodes.empty_node import ADDITIONS, EmptyNode
    from fts_control.wire import codecs, topics

    config = build({"controller.state_block": 4})
    names, n = config.joint_names, len(config.joint_names)
    states = codecs.JointStateCodec(names, config.control_period)
    with pytest.raises(ParameterError, match="adds only"):
        EmptyNode("controller_node", config, context=ros_context, adds=["decode", "sleep"])
    controller = EmptyNode("controller_node", config, context=ros_context, adds=list(ADDITIONS))
    try:
        sent: dict[str, list[bytes]] = {}
        for publisher in controller.publishers:
            publisher.publish = lambda raw, topic=publisher.topic_name: sent.setdefault(topic, []).append(raw)
        assert controller.has_parameter("controller.state_block")  # the schema declared
        assert len(list(controller.timers)) == 4  # status, watchdog, the action's monitor, ~/controller_state
        on_state = next(s.callback for s in controller.subscriptions if s.topic_name == topics.JOINT_STATES.name)
        for k in range(8):
            on_state(states.encode_at(1_797_580_000_000_000_000 + k * 1_000_000, config.initial_position + 1e-4 * k, np.zeros(n), np.zeros(n)))
        commands = [codecs.CommandCodec(names).decode(raw) for raw in sent[topics.EFFORT_COMMAND.name]]
        assert len(commands) == 8 and len({command.tobytes() for command in commands}) == 8  # computed per state
        keys, rows = codecs.ControllerStateCodec(names, 4).decode(sent[topics.CONTROLLER_STATE.name][-1])
        assert keys.tolist() == [5, 6, 7, 8] and np.array_equal(rows[-1, 2], commands[-1])
        controller.publish_state_topic()
        assert len(sent["/controller_node/controller_state"]) == 1
    finally:
        controller.destroy_node()


def test_the_part_experiment_runs_the_node_as_it_is_and_each_part_interleaved_and_takes_medians():
    from fts_control.analysis.bench_nodes import AS_IT_IS, empty_node_adds, part_costs
    from fts_control.nodes.empty_node import ADDS_ENVIRONMENT

    calls = []

    def measure(config, priority, replaced, adds):
        calls.append((replaced, adds))
        us = 300.0 if replaced is None else 100.0 + 10.0 * len(adds)
        name = "observer_node" if replaced is None else "empty_node.observer_node"
        return {"processes": {name: {"us": us + len(calls), "threads": {"main": us}}}, "arm_rate_hz": 900.0}

    costs = part_costs("observer_node", ["", "decode"], 4.0, 3, measure=measure)
    assert calls == [(None, ""), ("observer_node", ""), ("observer_node", "decode"),
                     ("observer_node", ""), ("observer_node", "decode"), (None, ""),
                     ("observer_node", "decode"), (None, ""), ("observer_node", "")]
    assert list(costs["variants"]) == [AS_IT_IS, "", "decode"]
    assert [costs["variants"][name]["us"] for name in costs["variants"]] == [306.0, 104.0, 165.0]
    assert costs["variants"]["decode"]["threads"] == {"main": 160.0} and costs["variants"][""]["arm_rate_hz"] == 900.0
    with empty_node_adds("decode,compute"):
        assert os.environ[ADDS_ENVIRONMENT] == "decode,compute"
    assert ADDS_ENVIRONMENT not in os.environ


def test_the_readme_speed_table_is_replaced_between_its_markers_and_refused_without_them():
    from fts_control.analysis.bench_report import SPEED_TABLE_END, SPEED_TABLE_START, BenchError, with_speed_table

    result = document([figure("simulate", 100.0)], quick=False)
    text = f"# Title\n\n## Speed\n\n{SPEED_TABLE_START}\nold table\n{SPEED_TABLE_END}\n\n## Next\n"
    written = with_speed_table(text, result)
    assert "old table" not in written and written.startswith("# Title\n\n## Speed\n\n" + SPEED_TABLE_START + "\n")
    assert written.endswith(f"{SPEED_TABLE_END}\n\n## Next\n")
    assert "| simulate measured | 100.0 (× faster) | `fts-control bench --only simulate` |" in written
    assert with_speed_table(written, result) == written
    with pytest.raises(BenchError, match="no speed table"):
        with_speed_table("# Title\n", result)


def test_the_performance_page_gives_each_node_against_the_empty_node_per_thread_group():
    details = {"node_over_empty": 1.5, "priority": 0, "threads": {"main": {"node_us": 200.0, "empty_us": 120.0},
                                                                   "dds.udp": {"node_us": 100.0, "empty_us": 80.0},
                                                                   "dds.ev": {"node_us": 0.2, "empty_us": 0.1}}}
    node = Figure("node_controller", "controller_node's CPU per state", 300.0, "µs CPU per state", 200.0, "empty_node",
                  2 / 3, "empty ÷ node", "fts-control bench --only nodes", details)
    fifo = Figure("node_controller_fifo", "the same under SCHED_FIFO 40", 250.0, "µs CPU per state", 200.0, "empty_node",
                  0.8, "empty ÷ node", "fts-control bench --only nodes --priority 40",
                  {"node_over_empty": 1.25, "priority": 40, "threads": {}})
    lines = performance_page(document([node, fifo], quick=False)).splitlines()
    start = lines.index("| node, scheduler | node ÷ empty node | thread group | node | empty node |")
    assert lines[start + 2:start + 6] == ["| controller_node, default scheduler | 1.50× | all | 300.0 | 200.0 |",
                                          "| | | main | 200.0 | 120.0 |", "| | | dds.udp | 100.0 | 80.0 |",
                                          "| controller_node, SCHED_FIFO 40 | 1.25× | all | 250.0 | 200.0 |"]


def test_the_controllers_predictor_keeps_no_command_per_state_without_a_latency_and_a_bounded_few_with_one():
    """controller_node tells its predictor of every command it sends (per state, at 1 kHz)."""
    from fts_control.core.prediction import StatePredictor

    config = build({})
    position, velocity, estimate = config.initial_position, config.initial_velocity, np.zeros(2)
    for latency, kept in ((0.0, 0), (0.005, 6)):  # 5 ms at 1 kHz: the commands of the last 5 states and the one held
        predictor = StatePredictor(config, latency)
        for k in range(2000):
            time = k * 1e-3
            predictor.predict(time, position, velocity, estimate)
            predictor.sent(time, np.zeros(2))
        assert len(predictor._sent) == kept, latency


def test_only_given_several_times_selects_every_figure_named_in_the_benchmarks_order():
    from fts_control.commands.bench import _selected

    assert _selected(["urdf_panda", "simulate,urdf_ur5"]) == ["simulate", "urdf_ur5", "urdf_panda"]
    assert _selected(None) == list(FIGURES)
    assert _selected(["simulate", "warp"]).startswith("--only simulate,warp: no figure warp")

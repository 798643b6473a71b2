"""`fts-control bench-graph` reports, per process, the medians of the runs' CPU per state beside
their other figures, for each scheduler it ran under (synthetic runs: no graph is started)."""

from __future__ import annotations

from fts_control.commands.bench_graph import format_bench, with_medians


def run_figures(priority: int, got: int, cpu: dict[str, tuple[float, float]] | None) -> dict:
    """The figures of one realtime run as measure() returns them; ``cpu``: name -> (µs per state, core share)."""
    return {
        "mode": "realtime", "priority": priority, "steps_per_s": None,
        "rate_hz": {"mujoco_arm_node": 990.0, "trajectory_node": 1.0, "observer_node": 990.0, "controller_node": 980.0},
        "latency_ms": {"p50": 0.5, "p99": 1.0}, "late_commands": 10, "late_share": 0.001, "commands_per_state": 0.999,
        "safe_episodes": 0, "error_after_1s_rad": {"p99": [0.001, 0.002], "max": [0.003, 0.004]},
        "cpu": None if cpu is None else {"window_s": [5.0, 15.0], "states": 10_000, "processes": {
            name: {"cpu_us_per_state": us, "core_share": share} for name, (us, share) in cpu.items()}},
        "fifo_priority": {"mujoco_arm_node": got, "trajectory_node": got, "observer_node": got, "controller_node": got},
        "failures": [],
    }


def test_each_process_gets_the_median_of_its_cpu_figures_over_the_runs_and_a_line_beside_the_run_figures():
    result = with_medians({
        "realtime mujoco_arm_node 1000 Hz, default scheduler": [
            run_figures(0, 0, {"controller_node": (160.0, 0.16), "combined_node": (300.0, 0.30)}),
            run_figures(0, 0, {"controller_node": (140.0, 0.14), "combined_node": (320.0, 0.32)}),
            run_figures(0, 0, {"controller_node": (150.0, 0.15)}),  # combined_node missing from this run's window
        ],
        "realtime mujoco_arm_node 1000 Hz, SCHED_FIFO 20": [
            run_figures(20, 20, {"controller_node": (120.0, 0.12)}),
            run_figures(20, 20, None),  # no window in this run
        ],
    })
    assert result["median"]["realtime mujoco_arm_node 1000 Hz, default scheduler"]["cpu"] == {
        "combined_node": {"cpu_us_per_state": 310.0, "core_share": 0.31},
        "controller_node": {"cpu_us_per_state": 150.0, "core_share": 0.15},
    }
    lines = format_bench(result).splitlines()
    assert len(lines) == 4
    assert lines[0].startswith("realtime mujoco_arm_node 1000 Hz, default scheduler: slowest per-state node 980.0 Hz")
    assert lines[1] == ("  CPU per state, middle half of the run: combined_node 310 µs (31.0 % of a core), "
                        "controller_node 150 µs (15.0 % of a core)")
    assert lines[2].startswith("realtime mujoco_arm_node 1000 Hz, SCHED_FIFO 20: ")
    assert lines[3] == "  CPU per state, middle half of the run: controller_node 120 µs (12.0 % of a core)"


def test_a_refused_sched_fifo_is_said_first():
    result = with_medians({"realtime plant_node, SCHED_FIFO 20": [run_figures(20, 0, None)]})
    lines = format_bench(result).splitlines()
    assert lines[0].startswith("SCHED_FIFO was refused to controller_node, mujoco_arm_node, observer_node, trajectory_node")
    assert lines[2] == "  CPU: n/a (no two statuses of the arm in the middle half of the run)"

"""CPU per state from /proc samples, without ROS: the middle half of the run, divided by the
states the arm published in it; a process that is gone is left out."""

from __future__ import annotations

import pytest

from fts_control.process_cpu import (
    CpuPerState, CpuSample, CpuSampler, ProcessCpu, cpu_per_state, mid_run_window, stat_cpu_ticks,
)


def test_utime_and_stime_are_read_after_the_command_name_whatever_it_holds():
    # pid (comm) state ppid pgrp session tty_nr tpgid flags minflt cminflt majflt cmajflt utime stime ...
    stat = "4242 (python3 (a) b) S 1 4242 4242 0 -1 4194560 1000 0 3 0 137 42 5 6 20 0 7 0 12345 0\n"
    assert stat_cpu_ticks(stat) == 137 + 42


def samples_of(times, states, ticks):
    return [CpuSample(time, count, dict(zip(ticks, values))) for time, count, *values in
            zip(times, states, *ticks.values())]


def test_the_window_is_the_middle_half_of_the_sampled_span_and_cpu_is_divided_by_its_states():
    # Statuses every second for 10 s; the arm's rate moves (a slow start, a stall at t = 5).
    times = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    states = [0, 200, 900, 1900, 2900, 2950, 3950, 4950, 5950, 6950, 7000]
    ticks = {"controller_node": [0, 90, 140, 190, 240, 250, 300, 350, 400, 450, 460],
             "mujoco_arm_node": [0, 40, 70, 95, 120, 130, 155, 180, 205, 230, 235]}
    samples = samples_of(times, states, ticks)
    assert mid_run_window(samples) == (samples[3], samples[7])  # from 2.5 s to 7.5 s: the samples of 3..7 s
    figures = cpu_per_state(samples, ticks_per_s=100)
    # 3050 states in 4 s; the controller 160 ticks = 1.6 s of CPU, the arm 85 ticks = 0.85 s
    assert figures == CpuPerState((3.0, 7.0), 3050, {
        "controller_node": ProcessCpu(1.6 / 3050 * 1e6, 1.6 / 4.0),
        "mujoco_arm_node": ProcessCpu(0.85 / 3050 * 1e6, 0.85 / 4.0),
    })


def test_a_process_missing_at_either_end_of_the_window_is_left_out():
    samples = [CpuSample(0.0, 0, {"a": 0, "b": 0}), CpuSample(1.0, 1000, {"a": 10, "b": 5}),
               CpuSample(2.0, 2000, {"a": 20, "b": 10}), CpuSample(3.0, 3000, {"a": 30}),
               CpuSample(4.0, 4000, {"a": 40})]
    figures = cpu_per_state(samples, ticks_per_s=10)
    assert figures.window_s == (1.0, 3.0) and figures.states == 2000
    assert figures.processes == {"a": ProcessCpu(2.0 / 2000 * 1e6, 1.0)}


@pytest.mark.parametrize("samples", [
    [],
    [CpuSample(0.0, 0, {"a": 0})],
    [CpuSample(0.0, 0, {"a": 0}), CpuSample(10.0, 10_000, {"a": 100})],  # nothing inside the middle half
    [CpuSample(t, 500, {"a": 10 * t}) for t in range(10)],  # the arm published nothing in the window
])
def test_without_two_samples_and_new_states_in_the_middle_half_there_are_no_figures(samples):
    assert cpu_per_state(samples, ticks_per_s=100) is None


def test_the_sampler_takes_a_sample_each_time_the_count_moves_and_skips_a_process_that_is_gone():
    counts = iter([None, 10, 10, 25, 25, 40])
    clock = iter([1.5, 2.5, 3.5])
    ticks = {100: iter([7, 9, 11]), 200: iter([3, 4])}

    def read_ticks(pid: int) -> int:
        try:
            return next(ticks[pid])
        except StopIteration:
            raise ProcessLookupError(pid) from None

    sampler = CpuSampler({"observer_node": 100, "recorder_node": 200}, lambda: next(counts), read_ticks, lambda: next(clock))
    for _ in range(6):
        sampler.poll()
    assert sampler.samples == [CpuSample(1.5, 10, {"observer_node": 7, "recorder_node": 3}),
                               CpuSample(2.5, 25, {"observer_node": 9, "recorder_node": 4}),
                               CpuSample(3.5, 40, {"observer_node": 11})]

"""CPU per thread group from /proc: Fast DDS's numbered threads add up under one name, the
first thread is the main one, and the figures between two samples are split by group."""

from __future__ import annotations

import os
import threading

from fts_control.process_cpu import MAIN_THREAD, CpuSample, ProcessCpu, cpu_between, thread_cpu_ticks, thread_group


def test_trailing_instance_numbers_are_left_out_of_a_thread_group():
    assert thread_group("dds.udp.7412") == "dds.udp"
    assert thread_group("dds.asyn.0.1") == "dds.asyn"
    assert thread_group("dds.ev") == "dds.ev"
    assert thread_group("worker-12") == "worker"
    assert thread_group("42") == "42"  # nothing but a number: kept


def test_this_process_has_its_main_thread_and_a_second_thread_under_its_own_name():
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)  # its comm is the process's (Python 3.11 names no native thread)
    worker.start()
    try:
        groups = thread_cpu_ticks(os.getpid())
    finally:
        stop.set()
        worker.join()
    with open("/proc/self/comm") as comm:  # a new thread starts with its creator's name
        worker_group = thread_group(comm.read())
    assert {MAIN_THREAD, worker_group} <= set(groups) and worker_group != MAIN_THREAD
    assert all(isinstance(ticks, int) and ticks >= 0 for ticks in groups.values())


def test_cpu_between_two_samples_is_split_by_thread_group_and_a_group_missing_at_one_end_is_left_out():
    start = CpuSample(10.0, 1000, {"observer_node": 100}, {"observer_node": {"main": 60, "dds.shm": 30, "gone": 10}})
    end = CpuSample(12.0, 3000, {"observer_node": 180}, {"observer_node": {"main": 110, "dds.shm": 60, "new": 5}})
    figures = cpu_between(start, end, ticks_per_s=100)
    assert figures.window_s == (0.0, 2.0) and figures.states == 2000
    # 80 ticks = 0.8 s over 2000 states and 2 s; main 50 ticks, dds.shm 30 ticks
    assert figures.processes == {"observer_node": ProcessCpu(0.8 / 2000 * 1e6, 0.4,
                                                             {"main": 0.5 / 2000 * 1e6, "dds.shm": 0.3 / 2000 * 1e6})}

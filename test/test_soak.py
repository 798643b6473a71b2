"""The soak's minute-by-minute figures and verdict from a recorded run and its statuses: counts
per minute, counters as differences of growing totals, memory growth, and an excursion judged by
the faults logged beside it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from fts_control.analysis.soak import MINUTE_US, SoakMinute, Status, soak_minutes, soak_problems

T0 = 1_797_580_000_000_000  # µs: the first state's stamp


def recorded(minutes: float, excursion_at_s: float | None = None, safe_at_s=()) -> SimpleNamespace:
    """A 1 kHz realtime run as load_run gives it: every state answered, |e| 1e-3 rad, one
    excursion of 0.1 rad; the safe episodes keyed to the states at ``safe_at_s``."""
    keys = T0 + np.arange(int(minutes * 60_000)) * 1000
    time = (keys - T0) * 1e-6
    error = np.full((keys.size, 2), 1e-3)
    if excursion_at_s is not None:
        error[int(excursion_at_s * 1000)] = 0.1
    trace = SimpleNamespace(time=time, error=error)
    return SimpleNamespace(state_keys=keys, command_keys=keys, steps_recorded=keys,
                           trace=trace, safe_episode_keys=np.array([T0 + int(s * 1e6) for s in safe_at_s], dtype=np.int64))


def statuses(minutes: float, rss_growth_kib_per_minute: int = 0, late_at_s=(), late_checks_at_s=()) -> list[Status]:
    """Two statuses a second of the controller and the arm, with growing counters: the arm's late
    commands at ``late_at_s``, the controller's late watchdog checks at ``late_checks_at_s``."""
    reports = []
    for half_second in range(int(minutes * 120) + 1):
        t = half_second * 500_000
        late = sum(1 for s in late_at_s if s * 1e6 <= t)
        late_checks = sum(1 for s in late_checks_at_s if s * 1e6 <= t)
        rss = 200_000 + rss_growth_kib_per_minute * t // MINUTE_US
        reports.append(Status(T0 + t, {"node": "controller_node", "counters": {"estimate_lost": 0, "late_checks": late_checks},
                                       "rss_kib": rss}))
        reports.append(Status(T0 + t, {"node": "mujoco_arm_node", "counters": {"late_commands": late},
                                       "rss_kib": 150_000}))
    return reports


def test_each_minute_counts_its_states_commands_and_the_faults_logged_in_it():
    minutes = soak_minutes(recorded(3.0, safe_at_s=(70.0,)), statuses(3.0, late_at_s=(65.0, 66.0, 130.0)))
    assert [m.minute for m in minutes] == [0, 1, 2]
    assert [m.states for m in minutes] == [60_000, 60_000, 60_000]
    assert [m.commands_per_state for m in minutes] == [1.0, 1.0, 1.0]
    assert [m.safe_episodes for m in minutes] == [0, 1, 0]
    assert [m.counters["late_commands"] for m in minutes] == [0, 2, 1]
    assert [m.error_max for m in minutes] == [1e-3, 1e-3, 1e-3]
    assert minutes[0].rss_mib == {"controller_node": 200_000 / 1024, "mujoco_arm_node": 150_000 / 1024}


def test_the_first_second_is_left_out_of_the_error():
    minutes = soak_minutes(recorded(1.0, excursion_at_s=0.5), statuses(1.0))
    assert minutes[0].error_max == 1e-3


def test_an_excursion_without_a_logged_fault_fails_and_one_beside_a_fault_does_not():
    lonely = soak_minutes(recorded(3.0, excursion_at_s=150.0), statuses(3.0))
    assert soak_problems(lonely) == ["minute 2: |e| reached 0.1000 rad (limit 0.02) with no logged fault in it "
                                     "or the minute before"]
    after_a_stall = soak_minutes(recorded(3.0, excursion_at_s=150.0), statuses(3.0, late_at_s=(110.0,)))
    assert soak_problems(after_a_stall) == []
    controller_starved = soak_minutes(recorded(3.0, excursion_at_s=150.0), statuses(3.0, late_checks_at_s=(149.0,)))
    assert [m.counters["late_checks"] for m in controller_starved] == [0, 0, 1]
    assert soak_problems(controller_starved) == []


def test_memory_that_grows_beyond_the_limit_fails():
    growing = soak_minutes(recorded(4.0), statuses(4.0, rss_growth_kib_per_minute=2048))
    assert soak_problems(growing) == ["controller_node's memory grew 6.0 MiB from the end of minute 0 to the end "
                                      "of minute 3 (limit 5 MiB)"]
    assert soak_problems(soak_minutes(recorded(4.0), statuses(4.0, rss_growth_kib_per_minute=1024))) == []


def test_the_memory_of_the_stop_alone_is_not_the_runs():
    # 3 minutes and 0.05 s: the last minute holds the stop's 50 states, while the nodes tear down
    run = soak_minutes(recorded(3.0 + 0.05 / 60), statuses(3.0 + 0.05 / 60))
    torn_down = [SoakMinute(m.minute, m.states, m.commands_per_state, m.safe_episodes, m.error_p99, m.error_max, m.counters,
                            {node: mib + (6.0 if m.minute == 3 else 0.0) for node, mib in m.rss_mib.items()}) for m in run]
    assert [m.states for m in torn_down] == [60_000, 60_000, 60_000, 50]
    assert soak_problems(torn_down) == []
    torn_down[2].rss_mib["controller_node"] += 6.0  # grown while the arm still ran: a failure
    assert soak_problems(torn_down) == ["controller_node's memory grew 6.0 MiB from the end of minute 0 to the end "
                                        "of minute 2 (limit 5 MiB)"]


def test_a_minute_without_states_has_no_figures():
    empty = SoakMinute(5, 0, None, 0, None, None)
    assert empty.faults == 0 and soak_problems([empty]) == []

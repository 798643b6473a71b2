"""The realtime watchdog's rules (logic.realtime.Watchdog), without ROS: when a silent input is
stale, and why a check the host ran late does not decide at once."""

from __future__ import annotations

from fts_control.logic.realtime import Freshness, Watchdog

MS = 1_000_000  # ns
TIMEOUT_MS = 50  # the default safety.input_timeout: checks every 10 ms


def checks(watchdog: Watchdog, times_ms) -> list[Freshness]:
    return [watchdog.check(t * MS) for t in times_ms]


def test_checks_on_time_see_the_input_stale_at_the_first_check_past_the_timeout():
    watchdog = Watchdog(TIMEOUT_MS / 1e3)
    assert watchdog.check_period == 0.01
    assert watchdog.check(0) is Freshness.UNCHANGED  # nothing arrived yet: never stale
    watchdog.feed(5 * MS)
    assert checks(watchdog, (10, 20, 30, 40, 50, 55)) == [Freshness.UNCHANGED] * 6  # 50 ms of silence is not stale
    assert watchdog.check(60 * MS) is Freshness.WENT_STALE
    assert watchdog.stale
    assert watchdog.check(70 * MS) is Freshness.UNCHANGED  # stale already
    assert watchdog.feed(71 * MS) is Freshness.FRESH_AGAIN and not watchdog.stale


def test_a_late_check_defers_and_the_next_check_on_time_decides():
    watchdog = Watchdog(TIMEOUT_MS / 1e3)
    watchdog.feed(0)
    assert watchdog.check(10 * MS) is Freshness.UNCHANGED
    # the process was not scheduled for 70 ms: the check comes 70 ms after the one before
    assert watchdog.check(80 * MS) is Freshness.DEFERRED
    assert not watchdog.stale
    assert watchdog.check(90 * MS) is Freshness.WENT_STALE  # on time again, and still no state


def test_the_states_queued_behind_a_late_check_keep_the_input_fresh():
    watchdog = Watchdog(TIMEOUT_MS / 1e3)
    watchdog.feed(0)
    assert checks(watchdog, (10, 80)) == [Freshness.UNCHANGED, Freshness.DEFERRED]
    assert watchdog.feed(81 * MS) is Freshness.UNCHANGED  # the state that waited behind the check
    assert checks(watchdog, (90, 100)) == [Freshness.UNCHANGED, Freshness.UNCHANGED]
    assert not watchdog.stale


def test_late_checks_decide_once_the_silence_is_twice_the_timeout():
    watchdog = Watchdog(TIMEOUT_MS / 1e3)
    watchdog.feed(0)
    assert checks(watchdog, (10, 60, 100)) == [Freshness.UNCHANGED, Freshness.DEFERRED, Freshness.DEFERRED]
    assert watchdog.check(140 * MS) is Freshness.WENT_STALE  # late again, but 140 ms > 2 x 50 ms
    first_late = Watchdog(TIMEOUT_MS / 1e3)
    first_late.feed(0)
    assert first_late.check(30 * MS) is Freshness.UNCHANGED
    assert first_late.check(101 * MS) is Freshness.WENT_STALE  # 71 ms late, but 101 ms of silence


def test_a_check_exactly_two_periods_after_the_one_before_is_on_time():
    watchdog = Watchdog(TIMEOUT_MS / 1e3)
    watchdog.feed(0)
    assert checks(watchdog, (40, 60)) == [Freshness.UNCHANGED, Freshness.WENT_STALE]  # 20 ms: not late

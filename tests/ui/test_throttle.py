"""Failed logins: a name (or an address) is refused for a while after too many failures."""
from pbdcell_ui.throttle import LoginThrottle
from tests.conftest import ManualClock


def test_the_fifth_failure_locks_the_name_for_the_lockout():
    clock = ManualClock()
    throttle = LoginThrottle(max_failures=5, window_s=300, lockout_s=60, clock=clock)
    for _ in range(4):
        throttle.failed(["operator:alice"])
        assert throttle.retry_after_s(["operator:alice"]) == 0
    throttle.failed(["operator:alice"])
    assert throttle.retry_after_s(["operator:alice"]) == 60
    assert throttle.retry_after_s(["operator:bob"]) == 0   # others are not affected
    clock.now += 59
    assert throttle.retry_after_s(["operator:bob", "operator:alice"]) == 1
    clock.now += 1
    assert throttle.retry_after_s(["operator:alice"]) == 0


def test_failures_older_than_the_window_do_not_count_and_success_forgets():
    clock = ManualClock()
    throttle = LoginThrottle(max_failures=3, window_s=10, lockout_s=60, clock=clock)
    throttle.failed(["a"])
    throttle.failed(["a"])
    clock.now += 11
    throttle.failed(["a"])
    assert throttle.retry_after_s(["a"]) == 0    # only one failure in the last 10 s
    throttle.failed(["a"])
    throttle.succeeded(["a"])
    throttle.failed(["a"])
    throttle.failed(["a"])
    assert throttle.retry_after_s(["a"]) == 0    # the success reset the count


def test_made_up_names_do_not_grow_memory_without_bound():
    from pbdcell_ui import throttle as module

    limit, module.MAX_TRACKED = module.MAX_TRACKED, 100
    try:
        throttle = LoginThrottle()
        for k in range(1000):
            throttle.failed([f"operator:guess-{k}"])
        assert len(throttle._failures) <= 100
    finally:
        module.MAX_TRACKED = limit

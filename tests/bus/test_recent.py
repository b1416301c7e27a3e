from pbdcell.bus.recent import RecentWindow
from tests.conftest import ManualClock


def test_only_the_last_span_counts():
    clock = ManualClock(100.0)
    window = RecentWindow(1.0, clock)
    for k in range(5):
        window.add(k)
        clock.now += 0.3       # events at 100.0, 100.3, 100.6, 100.9, 101.2
    assert window.values() == [2, 3, 4]   # read at 101.5: 100.5 and later
    clock.now += 10
    assert window.values() == []


def test_events_without_values_count_as_a_rate():
    clock = ManualClock(100.0)
    window = RecentWindow(1.0, clock)
    for _ in range(256):       # two seconds at 128 Hz (exact in binary), read at the last event
        clock.now += 1 / 128
        window.add()
    assert len(window.values()) == 129   # the last second, both ends included

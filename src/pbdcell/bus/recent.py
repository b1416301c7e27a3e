"""The last second of a stream, for status topics: how many events, and their values.

Appended per frame on the data path, read once a second by the status thread; the lock keeps
the two apart and the list never holds more than one span of events.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any, Callable


class RecentWindow:
    def __init__(self, span_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.span_s, self._clock = span_s, clock
        self._events: deque[tuple[float, Any]] = deque()
        self._lock = threading.Lock()

    def add(self, value: Any = None) -> None:
        with self._lock:
            self._events.append((self._clock(), value))

    def values(self) -> list:
        """The values of the events of the last span, oldest first (their count is the rate)."""
        since = self._clock() - self.span_s
        with self._lock:
            while self._events and self._events[0][0] < since:
                self._events.popleft()
            return [value for _, value in self._events]

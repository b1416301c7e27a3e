"""Failed logins slow a password guesser down: after too many failures in a window, an operator
name (or a browser's address) is refused for a while, before any password work is done.

Pure bookkeeping with an injected clock; the app decides the keys and answers 429.
"""
from __future__ import annotations

import threading
import time
from collections import OrderedDict
from typing import Callable, Iterable

MAX_TRACKED = 10_000  # names an attacker makes up must not grow memory without bound


class LoginThrottle:
    def __init__(self, max_failures: int = 5, window_s: float = 300.0, lockout_s: float = 60.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.max_failures, self.window_s, self.lockout_s, self._clock = max_failures, window_s, lockout_s, clock
        self._failures: OrderedDict[str, list[float]] = OrderedDict()
        self._locked_until: dict[str, float] = {}
        self._lock = threading.Lock()

    def retry_after_s(self, keys: Iterable[str]) -> float:
        """0 if every key may try now, else the seconds until the last lockout among them ends."""
        now = self._clock()
        with self._lock:
            waits = [self._locked_until.get(key, 0.0) - now for key in keys]
        return max([0.0, *waits])

    def failed(self, keys: Iterable[str]) -> None:
        now = self._clock()
        with self._lock:
            for key in keys:
                recent = [t for t in self._failures.pop(key, []) if now - t < self.window_s] + [now]
                self._failures[key] = recent
                if len(recent) >= self.max_failures:
                    self._locked_until[key] = now + self.lockout_s
                    self._failures[key] = []
            while len(self._failures) > MAX_TRACKED:
                oldest, _ = self._failures.popitem(last=False)
                self._locked_until.pop(oldest, None)

    def succeeded(self, keys: Iterable[str]) -> None:
        with self._lock:
            for key in keys:
                self._failures.pop(key, None)
                self._locked_until.pop(key, None)

"""A test's own view of the bus: collect decoded messages of some topics."""
from __future__ import annotations

import threading
import time

import zenoh

from pbdcell.bus.contract import TOPICS


class Collector:
    def __init__(self, session: zenoh.Session, cell_id: str, *topics: str) -> None:
        self.messages: dict[str, list[dict]] = {name: [] for name in topics}
        self._lock = threading.Lock()
        self._subs = [session.declare_subscriber(TOPICS[name].key_for(cell_id), self._handler(name))
                      for name in topics]

    def _handler(self, name: str):
        schema = TOPICS[name].schema

        def on_sample(sample: zenoh.Sample) -> None:
            message = schema.decode(sample.payload.to_bytes())
            with self._lock:
                self.messages[name].append(message)
        return on_sample

    def count(self, name: str) -> int:
        with self._lock:
            return len(self.messages[name])

    def get(self, name: str) -> list[dict]:
        with self._lock:
            return list(self.messages[name])

    def wait_for(self, name: str, count: int, timeout_s: float = 20.0) -> list[dict]:
        deadline = time.monotonic() + timeout_s
        while self.count(name) < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{name}: {self.count(name)} of {count} messages after {timeout_s} s")
            time.sleep(0.05)
        return self.get(name)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

"""The test as the operator at the UI: it watches the simulator's ground truth and presses
the buttons (edges, demonstration) when the virtual operator starts and ends each stroke."""
from __future__ import annotations

import queue
import time

import zenoh

from pbdcell.bus.contract import SIM_TRUTH, TOPICS


class TruthPhases:
    """(scenario, phase) of the simulated operator, each time either changes."""

    def __init__(self, session: zenoh.Session, cell_id: str) -> None:
        self.events: queue.Queue = queue.Queue()
        self._sub = session.declare_subscriber(TOPICS["sim_truth"].key_for(cell_id), self._on_truth)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        message = SIM_TRUTH.decode(sample.payload.to_bytes())
        self.events.put((message["scenario"], message["phase"]))

    def transitions(self, timeout_s: float):
        deadline, last = time.monotonic() + timeout_s, None
        while time.monotonic() < deadline:
            try:
                event = self.events.get(timeout=0.5)
            except queue.Empty:
                continue
            if event != last:
                last = event
                yield event
        raise TimeoutError("the simulated operator did not finish in time")

    def close(self) -> None:
        self._sub.undeclare()

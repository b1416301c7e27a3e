"""Helpers shared by the UI tests: an accounts file and the UI service as a real process."""
from __future__ import annotations

import time
from pathlib import Path

import httpx

from pbdcell_ui.accounts import hash_password
from tests.conftest import free_port, wait_for_port

OPERATOR, PASSWORD = "alice", "weld-it-right"
TEACHER, TEACHER_PASSWORD = "tina", "show-it-twice"  # role teach: may not make the robot move


def write_accounts(directory: Path) -> Path:
    path = directory / "accounts.toml"
    path.write_text(f'[accounts.{OPERATOR}]\npassword = "{hash_password(PASSWORD)}"\n'
                    f'[accounts.{TEACHER}]\npassword = "{hash_password(TEACHER_PASSWORD)}"\nrole = "teach"\n')
    return path


def start_ui(processes, directory: Path, *extra: str) -> str:
    """Start `pbdcell ui` on a free port; returns its base URL once it answers."""
    port = free_port()
    processes.start("ui", "ui", "--port", str(port), "--accounts-file", str(write_accounts(directory)), *extra)
    wait_for_port(port)
    return f"http://127.0.0.1:{port}"


def wait_for_health(base_url: str, services: tuple[str, ...], timeout_s: float = 15.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        health = httpx.get(f"{base_url}/api/state").json()["health"]
        if all(health.get(s) for s in services):
            return health
        time.sleep(0.1)
    raise TimeoutError(f"services not alive in the UI's view: {services}, health {health}")


def gateway_available() -> bool:
    try:
        import pbdcell_robot_gateway.main  # noqa: F401
    except ImportError:
        return False
    return True


class SimTruth:
    """The simulator's phase changes and scenario truths, for a test that plays the operator."""

    def __init__(self, session, cell_id: str = "test") -> None:
        import queue

        from pbdcell.bus.contract import SIM_SCENARIO, SIM_TRUTH, TOPICS

        self._events: queue.Queue = queue.Queue()
        self._empty = queue.Empty
        self.scenarios: dict[str, dict] = {}
        on_truth = lambda s: self._events.put(  # noqa: E731
            tuple(SIM_TRUTH.decode(s.payload.to_bytes())[k] for k in ("scenario", "phase")))
        on_scenario = lambda s: self._on_scenario(SIM_SCENARIO.decode(s.payload.to_bytes()))  # noqa: E731
        self._subs = [session.declare_subscriber(TOPICS["sim_truth"].key_for(cell_id), on_truth),
                      session.declare_subscriber(TOPICS["sim_scenario"].key_for(cell_id), on_scenario)]
        self._last = None

    def _on_scenario(self, message: dict) -> None:
        self.scenarios[message["scenario"]] = message["truth"]

    def transitions(self, timeout_s: float):
        """Yield (scenario, phase) whenever either changes; resumable across loops.

        Each step looks only at the newest frame's truth: clicking in a browser takes longer than a
        frame, and acting on a backlog would press the buttons late.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                event = self._events.get(timeout=0.5)
                while not self._events.empty():
                    event = self._events.get_nowait()
            except self._empty:
                continue
            if event != self._last:
                self._last = event
                yield event
        raise TimeoutError("the simulated operator did not get there in time")

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

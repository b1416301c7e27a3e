"""Helpers shared by the UI tests: an accounts file and the UI service as a real process."""
from __future__ import annotations

import time
from pathlib import Path

import httpx

from pbdcell_ui.accounts import hash_password
from tests.conftest import free_port, wait_for_port

OPERATOR, PASSWORD = "alice", "weld-it-right"


def write_accounts(directory: Path) -> Path:
    path = directory / "accounts.toml"
    path.write_text(f'[accounts.{OPERATOR}]\npassword = "{hash_password(PASSWORD)}"\n')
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

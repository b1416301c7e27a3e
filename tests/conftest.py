"""Shared fixtures: a real Zenoh router on a free loopback port, and service processes."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port: int, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port}")


class ManualClock:
    """A clock the test moves by hand (`clock.now += dt`), for code that takes a clock."""

    def __init__(self, now: float = 1000.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


class Processes:
    """Child processes of a test, stopped with SIGTERM (then SIGKILL) at the end."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env, self.log_dir, self.children = env, log_dir, []

    def start(self, name: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "wb")
        proc = subprocess.Popen([sys.executable, "-m", "pbdcell", *args], env={**self.env, **(env or {})},
                                stdout=log, stderr=subprocess.STDOUT)
        self.children.append((name, proc, log))
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def stop(self, proc: subprocess.Popen, timeout_s: float = 10.0) -> int:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                return proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                raise
        return proc.returncode

    def stop_all(self) -> None:
        for _, proc, log in reversed(self.children):
            try:
                self.stop(proc)
            except subprocess.TimeoutExpired:
                pass
            log.close()


@pytest.fixture
def router_endpoint(tmp_path):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    log = open(tmp_path / "router.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "pbdcell", "router", "--listen", endpoint],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        wait_for_port(port)
        yield endpoint
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture
def cell_env(router_endpoint, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PBD_")}
    # the tracker keeps its fixture reference across restarts: each test's own, not the checkout's var/
    env.update(PBD_CELL_ID="test", PBD_ZENOH_CONNECT=router_endpoint,
               PBD_TRACKER_FIXTURE_REFERENCE_PATH=str(tmp_path / "fixture-reference.json"))
    return env


@pytest.fixture
def processes(cell_env, tmp_path):
    procs = Processes(cell_env, tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture
def bus_session(router_endpoint):
    """A Zenoh client session of the test itself, on the test router."""
    import zenoh

    from pbdcell.bus.config import BusConfig

    session = zenoh.open(BusConfig(cell_id="test", connect=(router_endpoint,)).zenoh_config_object())
    yield session
    session.close()

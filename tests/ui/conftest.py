"""A cell for the UI tests, shared by a module's tests: router, services, `pbdcell ui`."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import Processes, free_port, wait_for_port


@dataclass
class UiCell:
    endpoint: str
    processes: Processes
    directory: Path


@pytest.fixture(scope="module")
def ui_cell(tmp_path_factory):
    """A router and an empty Processes on it; the module's fixtures start what they need."""
    directory = tmp_path_factory.mktemp("ui-cell")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router_log = open(directory / "router.log", "wb")
    router = subprocess.Popen([sys.executable, "-m", "pbdcell", "router", "--listen", endpoint],
                              stdout=router_log, stderr=subprocess.STDOUT)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PBD_")}
    env.update(PBD_CELL_ID="test", PBD_ZENOH_CONNECT=endpoint,
               PBD_TRACKER_FIXTURE_REFERENCE_PATH=str(directory / "fixture-reference.json"))
    processes = Processes(env, directory)
    try:
        wait_for_port(port)
        yield UiCell(endpoint, processes, directory)
    finally:
        processes.stop_all()
        router.send_signal(signal.SIGTERM)
        try:
            router.wait(10)
        except subprocess.TimeoutExpired:
            router.kill()
        router_log.close()

"""The service skeleton on a real router: liveliness, commands, clean exit on signals."""
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import zenoh

from pbdcell.bus.contract import health_key
from pbdcell.bus.service import request

SERVICE = textwrap.dedent("""
    from pbdcell.bus.config import load_bus_config
    from pbdcell.bus.service import running
    from pbdcell.errors import PbdError

    def double(args, operator):
        if "x" not in args:
            raise PbdError("double needs x")
        return {"x2": args["x"] * 2, "operator": operator}

    with running("tracker", load_bus_config()) as svc:
        svc.command("double", double)
        svc.wait()
""")


def liveliness_events(session, key):
    events = []
    sub = session.liveliness().declare_subscriber(key, lambda s: events.append(s.kind), history=True)
    return events, sub


def wait_until(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_service_announces_itself_answers_commands_and_exits_cleanly(cell_env, bus_session, signum):
    events, sub = liveliness_events(bus_session, health_key("test", "tracker"))
    proc = subprocess.Popen([sys.executable, "-c", SERVICE], env=cell_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert wait_until(lambda: zenoh.SampleKind.PUT in events), "no liveliness token"
        reply = request(bus_session, "test", "tracker", "double", {"x": 21}, operator="alice")
        assert reply == {"schema": "pbdcell.reply", "v": 1, "ok": True, "error": None,
                         "result": {"x2": 42, "operator": "alice"}}
        refused = request(bus_session, "test", "tracker", "double", {})
        assert refused["ok"] is False and refused["error"] == "double needs x"
        proc.send_signal(signum)
        assert proc.wait(10) == 0
        assert wait_until(lambda: zenoh.SampleKind.DELETE in events), "token not withdrawn"
    finally:
        if proc.poll() is None:
            proc.kill()
        sub.undeclare()
    log = proc.stdout.read().decode()
    assert '"msg": "stopped"' in log, log


def test_a_command_nobody_serves_gets_a_clear_error(bus_session):
    from pbdcell.errors import PbdError

    with pytest.raises(PbdError, match="no answer"):
        request(bus_session, "test", "planner", "nothing", timeout_s=0.5)


def test_a_service_waiting_for_an_absent_router_still_stops_on_sigterm(cell_env):
    from tests.conftest import free_port

    env = {**cell_env, "PBD_ZENOH_CONNECT": f"tcp/127.0.0.1:{free_port()}"}  # nobody listens there
    proc = subprocess.Popen([sys.executable, "-c", SERVICE], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        time.sleep(2.0)
        assert proc.poll() is None  # still waiting for the router, as it should
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()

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


def test_the_heartbeat_file_is_fresh_while_the_router_is_there_and_goes_stale_without_it(tmp_path):
    """What the containers' healthcheck reads instead of opening a Zenoh session of its own."""
    import os

    from tests.conftest import free_port, wait_for_port

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    beat = tmp_path / "alive"
    router = subprocess.Popen([sys.executable, "-m", "pbdcell", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PBD_")}
    env.update(PBD_CELL_ID="test", PBD_ZENOH_CONNECT=endpoint, PBD_HEARTBEAT_FILE=str(beat))
    service = subprocess.Popen([sys.executable, "-c", SERVICE], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_port(port)
        assert wait_until(beat.exists, 20), "no heartbeat from a ready service"
        first = beat.stat().st_mtime
        assert wait_until(lambda: beat.stat().st_mtime > first, 5), "the heartbeat does not advance"
        router.send_signal(signal.SIGKILL)
        router.wait(10)
        time.sleep(1.5)  # a touch may have been under way when the router went
        gone = beat.stat().st_mtime
        time.sleep(3.0)
        assert beat.stat().st_mtime == gone, "touched with no router"
        assert service.poll() is None
    finally:
        for proc in (service, router):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()



FAILING_HANDLER = textwrap.dedent("""
    import sys, time
    from pbdcell.bus.config import load_bus_config
    from pbdcell.bus.schema import Schema
    from pbdcell.bus.service import running

    PROBE = Schema("probe", 1, "a test message")
    with running("tracker", load_bus_config()) as svc:
        def fail(message):
            raise RuntimeError("publisher gone")
        svc.subscribe("pbd/test/probe", fail, schema=PROBE, inline=True)
        svc.ready()
        print("subscribed", flush=True)
        sys.stdin.readline()          # the test published one sample while running
        svc.stop.set()                # as a SIGTERM does: the service is shutting down from here
        print("stopping", flush=True)
        sys.stdin.readline()          # the test published one sample during the shutdown
""")


def test_a_failing_handler_is_an_error_while_running_and_not_during_shutdown(cell_env, bus_session):
    import json

    import msgpack

    proc = subprocess.Popen([sys.executable, "-c", FAILING_HANDLER], env={**cell_env, "PBD_LOG_LEVEL": "debug"},
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe = msgpack.packb({"schema": "probe", "v": 1})
    try:
        assert proc.stdout.readline().strip() == "subscribed"
        for expected in ("stopping", None):
            time.sleep(1.0)  # the subscription reaches the router before the sample is sent
            bus_session.put("pbd/test/probe", probe)
            time.sleep(1.0)
            proc.stdin.write("\n")
            proc.stdin.flush()
            if expected:
                assert proc.stdout.readline().strip() == expected
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    logs = [json.loads(line) for line in proc.stderr.read().splitlines() if line.startswith("{")]
    failures = [(entry["level"], entry["msg"]) for entry in logs if "handler failed" in entry["msg"]]
    assert failures[0] == ("error", "handler failed"), logs
    assert ("error", "handler failed") not in failures[1:], logs


def test_a_network_thread_subscription_delivers_each_sample_and_needs_inline(router_endpoint, bus_session):
    import threading

    import msgpack

    from pbdcell.bus.config import BusConfig
    from pbdcell.bus.schema import Schema
    from pbdcell.bus.service import running

    probe = Schema("probe", 1, "a test message")
    got, seen = [], threading.Event()
    with running("tracker", BusConfig(cell_id="test", connect=(router_endpoint,))) as svc:
        with pytest.raises(ValueError, match="needs inline"):
            svc.subscribe("pbd/test/probe-thread", got.append, schema=probe, network_thread=True)

        def handler(message):
            got.append((message["n"], threading.current_thread() is threading.main_thread()))
            if len(got) == 3:
                seen.set()

        svc.subscribe("pbd/test/probe-thread", handler, schema=probe, inline=True, network_thread=True)
        time.sleep(1.0)  # the subscription reaches the router before the samples are sent
        for n in range(3):
            bus_session.put("pbd/test/probe-thread", msgpack.packb({"schema": "probe", "v": 1, "n": n}))
        bus_session.put("pbd/test/probe-thread", b"\xc1")  # not msgpack: counted, never handed over
        assert seen.wait(10)
        time.sleep(0.3)
        assert got == [(0, False), (1, False), (2, False)]
        assert svc.bad_messages == 1

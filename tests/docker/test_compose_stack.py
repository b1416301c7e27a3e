"""`docker compose up` of the cell on the real engine: health, security, segments, faults, state.

Runs the services that exist (router, sim, capture, tracker, calibrator, planner); the
tests that need robot-gateway, sim-robot or the UI skip, saying so, until those exist.
"""
from __future__ import annotations

import json
import subprocess
import textwrap
import threading
import time
import urllib.request

import pytest
import zenoh

from pbdcell.bus.contract import TOPICS
from pbdcell.bus.service import request
from tests.docker.conftest import CELL, CORE, service_exists
from tests.docker.operator import TruthPhases

TIP_KEY = TOPICS["tip_pose"].key_for(CELL)


def router_denials(stack, since: str | None = None) -> list[dict]:
    """The router container's access-denial reports (JSON lines of `pbdcell router`), since an RFC 3339 time."""
    logs = stack.compose("logs", "--no-color", "--no-log-prefix", *(["--since", since] if since else []), "router")
    denials = []
    for line in logs.stdout.splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(entry, dict) and entry.get("msg") == "access denied":
            denials.append(entry)
    return denials


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() - 1))


def wait_until(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


class TipCounter:
    """Counts tip poses arriving at a client of the published router port."""

    def __init__(self, session: zenoh.Session) -> None:
        self.count = 0
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(TIP_KEY, self._on_tip)

    def _on_tip(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.count += 1

    def wait_for_more(self, n: int, timeout_s: float, what: str) -> None:
        start = self.count
        wait_until(lambda: self.count >= start + n, timeout_s, what)


def ok(reply: dict):
    assert reply["ok"], reply["error"]
    return reply["result"]


@pytest.fixture(scope="module")
def ui_session(stack):
    with stack.open("ui") as session:
        yield session


@pytest.fixture(scope="module")
def records():
    """What the teach cycle stored, for the persistence test at the end."""
    return {}


def test_profiles_default_is_simulated_and_hardware_drops_the_simulators(stack):
    default = set(stack.compose("config", "--services").stdout.split())
    hardware = set(stack.compose("--profile", "hardware", "config", "--services").stdout.split())
    cell = {"router", "capture", "tracker", "calibrator", "planner", "robot-gateway", "ui"}
    assert default == cell | {"sim", "sim-robot"}
    assert hardware == cell
    env = {"PBD_MOTIVE_ADDRESS": "192.0.2.10", "PBD_CONTROLLER_ADDRESS": "192.0.2.20"}
    stack.env.update(env)
    try:
        rendered = stack.compose("--profile", "hardware", "config").stdout
    finally:
        for name in env:
            stack.env.pop(name)
    assert "PBD_CAPTURE_SERVER: 192.0.2.10" in rendered
    assert "PBD_ROBOT_GATEWAY_CONTROLLER_HOST: 192.0.2.20" in rendered


def test_every_service_is_healthy_non_root_and_holds_no_secret_in_its_image(stack, images):
    for service in CORE:
        assert stack.health(service) == "healthy", service
    for service in CORE[1:]:
        assert stack.exec(service, "id", "-u").stdout.strip() == "10001", service
    # Secrets are mounted files, never in the image or its environment.
    password = stack.password("capture")
    assert stack.exec("capture", "cat", "/run/secrets/capture_password").stdout.strip() == password
    image_env = subprocess.run(["docker", "image", "inspect", "-f", "{{json .Config.Env}}", images["app"]],
                               capture_output=True, text=True, check=True).stdout
    assert password not in image_env and "PASSWORD=" not in image_env
    # Each service sees only its own secret.
    assert stack.exec("capture", "ls", "/run/secrets").stdout.split() == ["capture_password"]


def test_every_container_is_hardened_with_limits_and_rotated_logs(stack):
    for service in CORE:
        host = stack.inspect(service)["HostConfig"]
        assert host["ReadonlyRootfs"] is True, service
        assert "/tmp" in (host.get("Tmpfs") or {}), service
        assert host["CapDrop"] == ["ALL"] and not host.get("CapAdd"), service
        assert "no-new-privileges:true" in host["SecurityOpt"], service
        assert host["Memory"] > 0 and host["PidsLimit"] > 0, service
        assert host["LogConfig"]["Type"] == "json-file" and host["LogConfig"]["Config"]["max-size"], service
        # The tip's path (router, simulated Motive, capture, tracker) outweighs the rest under contention.
        assert host["CpuShares"] == (4096 if service in ("router", "sim", "capture", "tracker") else 256), service
    # Nothing in the runtime image installs anything.
    assert stack.exec("capture", "python", "-c", "import pip").returncode != 0
    assert stack.exec("capture", "python", "-c", "import setuptools").returncode != 0


def test_the_image_decodes_natnet_with_the_columnar_decoder(stack):
    decoder = stack.exec("capture", "python", "-c", "import pbdcell.natnet as n; print(n.FRAME_DECODER)")
    assert decoder.stdout.strip() == "columnar"


def test_tip_poses_flow_from_the_simulated_motive_through_the_secured_router(stack):
    with stack.open("plant") as plant:
        tips = TipCounter(plant)
        tips.wait_for_more(100, 30, "100 tip poses at a plant-side client")


def test_the_running_cell_breaks_no_rule_of_its_router(stack):
    """Before any test breaks a rule: every subscription, query and token of the running services is
    within the router's rules (the planner's subscription to capture's status was not: its refusal to
    record Motive's playback never saw the status)."""
    with stack.open("plant") as plant:
        TipCounter(plant).wait_for_more(20, 30, "tips, so every core service has declared what it uses")
    assert router_denials(stack) == []


@pytest.mark.parametrize("user, password", [(None, None), ("plant", "wrong"), ("intruder", "secret")],
                         ids=["anonymous", "wrong-password", "unknown-user"])
def test_the_router_container_refuses_clients_without_valid_credentials(stack, user, password):
    with pytest.raises(zenoh.ZError):
        stack.open(user, password, wait_s=3.0).close()


def test_only_the_ui_user_commands_services_in_the_container_cell(stack, ui_session):
    status = ok(request(ui_session, CELL, "planner", "status", operator="tester"))
    assert status["recording"] is False
    for user in ("plant", "capture", "tracker"):
        with stack.open(user) as session:
            replies = list(session.get(f"pbd/{CELL}/planner/cmd/start_demo", timeout=2.0))
            assert [r for r in replies if r.ok is not None] == [], user
    assert ok(request(ui_session, CELL, "planner", "status"))["recording"] is False


PROBE = textwrap.dedent("""
    import socket, sys
    def reach(host, port):
        try:
            socket.create_connection((host, port), timeout=3).close()
            return "open"
        except socket.gaierror:
            return "no-name"
        except OSError as error:
            return "refused" if isinstance(error, ConnectionRefusedError) else "unreachable"
    for target in sys.argv[1:]:
        host, port = target.rsplit(":", 1)
        print(target, reach(host, int(port)))
""")


def probe(stack, service: str, *targets: str) -> dict[str, str]:
    result = stack.exec(service, "python3", "-c", PROBE, *targets)
    assert result.returncode == 0, result.stderr
    return dict(line.split() for line in result.stdout.splitlines())


def test_segments_capture_reaches_the_router_but_nothing_on_the_robot_or_plant_side(stack, images):
    """Stand-ins listen on the robot and plant segments (where robot-gateway and the UI live)."""
    standins = {}
    try:
        for network in ("robot", "plant"):
            name = f"{stack.project}-standin-{network}"
            subprocess.run(["docker", "run", "--detach", "--rm", "--name", name, "--network",
                            f"{stack.project}_{network}", "--entrypoint", "python3", images["app"],
                            "-m", "http.server", "8000"], check=True, capture_output=True)
            standins[network] = name
        ips = {}
        for network, name in standins.items():
            fmt = "{{range .NetworkSettings.Networks}}{{.IPAddress}}{{end}}"
            ips[network] = subprocess.run(["docker", "inspect", "-f", fmt, name], capture_output=True, text=True,
                                          check=True).stdout.strip()
        tracker_ip = next(iter(stack.inspect("tracker")["NetworkSettings"]["Networks"].values()))["IPAddress"]
        # The router, on every segment, reaches both stand-ins: the probe can see "open".
        wait_until(lambda: set(probe(stack, "router", f"{ips['plant']}:8000", f"{ips['robot']}:8000").values())
                   == {"open"}, 30, "the stand-ins to listen")
        seen = probe(stack, "capture", "router:7447", f"{ips['robot']}:8000", f"{ips['plant']}:8000",
                     f"{tracker_ip}:7447", f"{standins['plant']}:8000", "tracker:7447")
        assert seen["router:7447"] == "open"
        assert seen[f"{ips['robot']}:8000"] != "open" and seen[f"{ips['plant']}:8000"] != "open", seen
        assert seen[f"{standins['plant']}:8000"] == "no-name" and seen["tracker:7447"] == "no-name", seen
    finally:
        for name in standins.values():
            subprocess.run(["docker", "rm", "--force", name], capture_output=True)


def restart_count(stack, service: str) -> int:
    return stack.inspect(service)["RestartCount"]


# SIGKILL the service process inside the container (a crash). `docker kill` would count as
# an operator's stop, which the restart policy respects.
CRASH = textwrap.dedent("""
    import os, signal
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmdline = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\\0")
        except OSError:
            continue
        if int(pid) != os.getpid() and any(part.endswith(b"pbdcell") for part in cmdline[:2]):
            os.kill(int(pid), signal.SIGKILL)
            print(pid)
""")


def crash(stack, service: str) -> int:
    """Crash the service; returns its container's restart count before the crash."""
    before = restart_count(stack, service)
    killed = stack.exec(service, "python3", "-c", CRASH)
    assert killed.stdout.split(), f"no pbdcell process found in {service}: {killed.stderr}"
    return before


def test_a_killed_capture_restarts_and_the_stream_recovers(stack):
    with stack.open("plant") as plant:
        tips = TipCounter(plant)
        tips.wait_for_more(50, 30, "tips before the crash")
        before = crash(stack, "capture")
        wait_until(lambda: restart_count(stack, "capture") > before, 60, "capture to be restarted")
        stack.wait_healthy("capture")
        tips.wait_for_more(100, 60, "tips after capture's restart")


def test_a_planner_killed_mid_demonstration_loses_no_acknowledged_sample(stack, ui_session):
    demo = ok(request(ui_session, CELL, "planner", "start_demo", operator="tester"))
    wait_until(lambda: ok(request(ui_session, CELL, "planner", "status"))["samples_stored"] >= 200, 60,
               "200 acknowledged samples")
    acknowledged = ok(request(ui_session, CELL, "planner", "status"))["samples_stored"]
    before = crash(stack, "planner")
    wait_until(lambda: restart_count(stack, "planner") > before, 60, "planner to be restarted")
    stack.wait_healthy("planner")
    demos = {d["id"]: d for d in ok(request(ui_session, CELL, "planner", "list_demos"))}
    kept = demos[demo["demonstration_id"]]
    assert kept["state"] == "interrupted"
    assert kept["samples"] >= acknowledged
    stored = ok(request(ui_session, CELL, "planner", "get_demo", {"id": kept["id"]}, timeout_s=20))
    assert len(stored["samples"]) == kept["samples"]


def test_after_a_router_restart_every_client_reconnects_by_itself(stack):
    with stack.open("plant") as plant:
        tips = TipCounter(plant)
        tips.wait_for_more(20, 30, "tips before the router restart")
        stack.compose("restart", "router", timeout_s=120)
        # Services and this client reconnect with back-off; nobody is restarted or re-opened.
        tips.wait_for_more(100, 90, "tips after the router restart")
    for service in CORE[1:]:
        stack.wait_healthy(service, timeout_s=60)
        assert restart_count(stack, service) <= 1, service  # capture and planner were crashed once above


def test_the_teach_cycle_runs_through_the_containers(stack, ui_session, records):
    cmd = lambda service, name, args=None: ok(request(ui_session, CELL, service, name, args, operator="tester",
                                                      timeout_s=20))
    # The virtual operator starts over with the calibration; capture re-connects to the new sim.
    stack.compose("stop", "sim", timeout_s=60)
    stack.compose("restart", "capture", timeout_s=60)
    # Watch the operator only now: the old sim's last phases (often mid-seam) would otherwise be
    # replayed from the queue and trigger a compute on empty edge buffers.
    truth = TruthPhases(ui_session, CELL)
    calibration = demo = None
    try:
        stack.compose("start", "sim", timeout_s=60)
        for scenario, phase in truth.transitions(timeout_s=420):
            if scenario == "calibration" and phase in ("x_line", "y_line"):
                cmd("calibrator", "start_edge", {"edge": phase[0]})
            elif scenario == "calibration" and phase in ("rest", "air"):
                cmd("calibrator", "stop_edge")
            elif scenario == "s_seam" and calibration is None:
                calibration = cmd("calibrator", "compute")
                time.sleep(0.5)  # the planner hears about the new frame
                cmd("planner", "start_demo")
            elif scenario != "s_seam" and calibration is not None:
                demo = cmd("planner", "stop_demo")
                break
    finally:
        truth.close()
    plan = cmd("planner", "plan", {"demonstration_id": demo["id"], "tolerance_mm": 0.2})
    assert plan["moves"] > 0 and [s["id"] for s in plan["seams"]] == ["seam-1"]
    records.update(calibration=calibration["id"], demonstration=demo["id"], plan=plan["plan_id"])


def test_compose_down_keeps_the_volumes_and_up_finds_every_record(stack, records):
    if not records:
        pytest.skip("needs the records of test_the_teach_cycle_runs_through_the_containers")
    stack.down(volumes=False)
    stack.up(*CORE)
    with stack.open("ui") as ui:
        history = ok(request(ui, CELL, "calibrator", "history", timeout_s=20))
        demos = ok(request(ui, CELL, "planner", "list_demos", timeout_s=20))
        plans = ok(request(ui, CELL, "planner", "list_plans", timeout_s=20))
        assert records["calibration"] in [c["id"] for c in history]
        assert [c["id"] for c in history if c["current"]] == [records["calibration"]]
        assert records["demonstration"] in [d["id"] for d in demos]
        assert records["plan"] in [p["id"] for p in plans]


def test_swapping_the_planner_for_another_container_on_the_same_topics(stack, images):
    """A replacement planner (another container, its own volume) logs in as `planner` and serves."""
    stack.compose("stop", "planner", timeout_s=60)
    name = f"{stack.project}-planner-swap"
    try:
        subprocess.run(["docker", "run", "--detach", "--rm", "--name", name, "--init",
                        "--network", f"{stack.project}_cell", "--read-only", "--tmpfs", "/tmp",
                        "--mount", f"type=bind,src={stack.secrets_dir / 'planner.password'},dst=/run/secrets/pw,ro",
                        "-e", f"PBD_CELL_ID={CELL}", "-e", "PBD_ZENOH_CONNECT=tcp/router:7447",
                        "-e", "PBD_ZENOH_USER=planner", "-e", "PBD_ZENOH_PASSWORD_FILE=/run/secrets/pw",
                        "-e", "PBD_PLANNER_DB_PATH=/tmp/planner.sqlite", images["app"], "planner"],
                       check=True, capture_output=True)
        with stack.open("ui") as ui:
            wait_until(lambda: any(r.ok for r in ui.liveliness().get(f"pbd/{CELL}/health/planner", timeout=2.0)),
                       60, "the replacement's health token")
            assert ok(request(ui, CELL, "planner", "list_demos", timeout_s=20)) == []  # its own, empty store
    finally:
        subprocess.run(["docker", "rm", "--force", name], capture_output=True)
        stack.compose("start", "planner", timeout_s=60)


# --- parts that need services still being written ----------------------------------------

def test_full_cycle_unattended_and_the_ui_reports_the_trace(stack, ui_session, records):
    """`pbdcell autopilot` (the operator, as user `ui`) runs calibrate, teach, plan and weld on the containers."""
    from pbdcell.autopilot import Autopilot
    from pbdcell.bus.client import client_service

    since = utc_now()
    stack.up("sim-robot", "robot-gateway", "ui")
    stack.compose("stop", "sim", timeout_s=60)  # the virtual operator starts over with a calibration
    stack.compose("restart", "capture", timeout_s=60)
    with client_service("autopilot", stack.bus("ui")) as svc:
        pilot = Autopilot(svc, operator="tester")  # after the old sim's last truth (see above)
        stack.compose("start", "sim", timeout_s=60)
        result = pilot.cycle(timeout_s=300)
    run = result["run"]
    assert run["state"] == "done" and run["executed"] == run["count"] == result["plan"]["moves"], run
    assert result["calibration"]["origin_error_mm"] < 0.5
    # The robot welds in its own user frame: the trace against the true seam is the cell's form error.
    assert run["form_error"]["median_mm"] < 0.3 and run["form_error"]["max_mm"] < 1.0, run["form_error"]
    port = stack.compose("port", "ui", "8080").stdout.strip().rsplit(":", 1)[1]

    def latest() -> dict:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=10) as response:
            return json.loads(response.read())["latest"]

    wait_until(lambda: (latest().get("robot_state") or {}).get("state") == "done", 60, "the UI to see the run done")
    trace = latest()["pen_trace"]
    # Watchers (no login) get the stored trace as its size only (docs/ui.md, "Security").
    assert trace["moves"] == run["count"] and trace["points_mm_count"] == run["pen_trace_points"]
    assert "points_mm" not in trace
    # The UI's API reports the run's form error itself: the autopilot's figure, from the bus alone.
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/run/form-error", timeout=30) as response:
        errors = json.loads(response.read())
    assert errors["run_id"] == run["run_id"] and errors["trace_points"] == run["pen_trace_points"]
    assert errors["against_true_seam"] == pytest.approx(run["form_error"], abs=1e-9), errors
    assert errors["against_plan"]["max_mm"] < 0.01, errors
    # the robot side, the UI and its healthchecks, and the whole cycle break no rule of the router
    assert router_denials(stack, since) == []
    records.update(run=run, form_error=errors)


def test_the_run_its_trace_and_the_clearance_survive_down_and_up(stack, records):
    """The gateway's run log (volume `runs`) holds the run, its pen trace and the clearance."""
    if "run" not in records:
        pytest.skip("needs the run of test_full_cycle_unattended_and_the_ui_reports_the_trace")
    run = records["run"]
    stack.down(volumes=False)
    stack.up(*CORE, "sim-robot", "robot-gateway", "ui")
    port = stack.compose("port", "ui", "8080").stdout.strip().rsplit(":", 1)[1]

    def get(path: str) -> dict:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=30) as response:
            return json.loads(response.read())

    # The fresh simulated controller has no trace: the form error comes from the gateway's log.
    wait_until(lambda: (get("/api/state")["latest"].get("robot_state") or {}).get("run_id") == run["run_id"], 60,
               "the UI to see the resumed gateway's last run")
    state = get("/api/state")["latest"]["robot_state"]
    assert state["state"] == "done" and state["cell_clear"] is False and state["armed"] is False, state
    assert not get("/api/state")["latest"].get("pen_trace")
    errors = get("/api/run/form-error")
    assert errors["run_id"] == run["run_id"] and errors["trace_points"] == records["form_error"]["trace_points"]
    # The stored trace against the stored plan: the same figures as before down/up. (Not the true
    # seam: that is the restarted simulator's live truth, which reaches the taught scenario again
    # only when its lap comes round; until then the nearest seam the UI knows is another one.)
    assert errors["against_plan"] == pytest.approx(records["form_error"]["against_plan"], abs=1e-9)
    with stack.open("ui") as ui:
        runs = ok(request(ui, CELL, "robot-gateway", "runs", timeout_s=20))
        assert runs[0]["id"] == run["run_id"] and runs[0]["outcome"] == "done"


def test_the_image_holds_exactly_the_pinned_versions(stack):
    """docker/constraints.txt is what the build installed: every distribution in the image at its pin."""
    from tests.project.test_constraints import pins

    listed = stack.exec("capture", "python", "-c", "import importlib.metadata as m, json; "
                        "print(json.dumps({d.metadata['Name']: d.version for d in m.distributions()}))")
    assert listed.returncode == 0, listed.stderr
    installed = {name.lower().replace("_", "-").replace(".", "-"): version
                 for name, version in json.loads(listed.stdout).items()}
    installed.pop("pbdcell")
    pinned = pins()
    assert installed == {name: pinned[name] for name in installed}, installed
    # Everything pinned is there, but the build tools the runtime image leaves out.
    assert set(pinned) - set(installed) == {"setuptools"}


@pytest.mark.skipif(not service_exists("pbdcell_ui.main"), reason="the UI service (pbdcell_ui) does not exist yet")
def test_the_ui_serves_the_plant_side_sees_the_cell_and_capture_cannot_reach_it(stack):
    stack.up("ui")
    port = stack.compose("port", "ui", "8080").stdout.strip().rsplit(":", 1)[1]

    def state() -> dict:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=10) as response:
            return json.loads(response.read())

    # The UI's own liveliness subscriber (through the router, as user `ui`) sees the cell.
    wait_until(lambda: all(state()["health"].get(s) for s in ("capture", "tracker", "planner")), 60,
               "the UI to report the services' health")
    assert state()["cell_id"] == CELL
    ui_ip = next(iter(stack.inspect("ui")["NetworkSettings"]["Networks"].values()))["IPAddress"]
    assert probe(stack, "router", f"{ui_ip}:8080")[f"{ui_ip}:8080"] == "open"
    seen = probe(stack, "capture", "ui:8080", f"{ui_ip}:8080")
    assert seen["ui:8080"] == "no-name" and seen[f"{ui_ip}:8080"] != "open", seen


def test_capture_cannot_reach_the_robot_side(stack):
    """The robot segment: robot-gateway reaches the controller; capture cannot, by name or by address."""
    stack.up("sim-robot", "robot-gateway")
    controller_ip = next(iter(stack.inspect("sim-robot")["NetworkSettings"]["Networks"].values()))["IPAddress"]
    assert probe(stack, "robot-gateway", "sim-robot:5151")["sim-robot:5151"] == "open"
    seen = probe(stack, "capture", "sim-robot:5151", f"{controller_ip}:5151")
    assert seen["sim-robot:5151"] == "no-name" and seen[f"{controller_ip}:5151"] != "open", seen

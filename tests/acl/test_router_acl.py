"""Every access rule of the cell router, each tested with a client that breaks it.

Each forbidden message is followed, on the same session, by one the rule allows; once
the allowed one has arrived, the forbidden one would have too (one link delivers in
order), so its absence is a refusal, not a race.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
import zenoh

from tests.acl.conftest import CELL, wait_until

SERVICES = ("capture", "tracker", "calibrator", "planner", "robot-gateway", "ui", "sim", "sim-robot")


class Inbox:
    """A subscription collecting the keys it receives."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.keys: list[str] = []
        self.sub = session.declare_subscriber(key, lambda s: self.keys.append(str(s.key_expr)))

    def wait_for(self, key: str) -> bool:
        return wait_until(lambda: key in self.keys)


@pytest.fixture(scope="module")
def ui(secured_router):
    with secured_router.open("ui") as session:
        yield session


@pytest.fixture(scope="module")
def everything(ui):
    """The UI watching the whole cell: whatever reaches the router and is routed, it sees."""
    return Inbox(ui, f"pbd/{CELL}/**")


# --- authentication -------------------------------------------------------------------

@pytest.mark.parametrize("user, password", [(None, None), ("capture", "wrong"), ("intruder", "x"), ("capture", "")],
                         ids=["anonymous", "wrong-password", "unknown-user", "empty-password"])
def test_a_client_without_valid_credentials_is_refused(secured_router, user, password):
    with pytest.raises(zenoh.ZError):
        secured_router.open(user, password if user is None else password).close()


# --- each service publishes only its own keys -------------------------------------------

@pytest.mark.parametrize("service", SERVICES)
def test_a_service_reaches_others_only_on_its_own_keys(secured_router, everything, service):
    other = "planner" if service != "planner" else "capture"
    own, foreign, command = (f"pbd/{CELL}/{service}/probe", f"pbd/{CELL}/{other}/from-{service}",
                             f"pbd/{CELL}/robot-gateway/cmd/start")
    with secured_router.open(service) as session:
        session.put(foreign, b"spoofed")
        if service != "robot-gateway":
            session.put(command, b"start")
        session.put(own, b"mine")
        assert everything.wait_for(own), f"{service}'s own key never arrived: the positive control failed"
    assert foreign not in everything.keys
    if service != "robot-gateway":
        assert command not in everything.keys


def test_the_plant_side_may_publish_nothing(secured_router, everything):
    with secured_router.open("plant") as plant, secured_router.open("capture") as capture:
        forbidden = (f"pbd/{CELL}/plant/from-plant", f"pbd/{CELL}/ui/from-plant",
                     f"pbd/{CELL}/robot-gateway/cmd/from-plant")
        for key in forbidden:
            plant.put(key, b"x")
        marker = f"pbd/{CELL}/capture/after-plant"
        # plant's puts went first; wait for an allowed put to pass, then look.
        capture.put(marker, b"x")
        assert everything.wait_for(marker)
    assert not set(forbidden) & set(everything.keys)


# --- health tokens cannot be spoofed ----------------------------------------------------

def test_a_service_cannot_declare_another_services_health_token(secured_router, ui):
    with secured_router.open("capture") as capture:
        spoof = capture.liveliness().declare_token(f"pbd/{CELL}/health/planner")
        own = capture.liveliness().declare_token(f"pbd/{CELL}/health/capture")

        def alive() -> set[str]:
            return {str(r.ok.key_expr) for r in ui.liveliness().get(f"pbd/{CELL}/health/*", timeout=2.0) if r.ok}

        assert wait_until(lambda: f"pbd/{CELL}/health/capture" in alive())
        assert f"pbd/{CELL}/health/planner" not in alive()
        spoof.undeclare()
        own.undeclare()


# --- commands: the UI only ----------------------------------------------------------

def serving_commands(secured_router, service: str, answer_bytes: bytes):
    """`service` answering every command with `answer_bytes`; yields the keys of the queries that reached it."""
    asked: list[str] = []
    with secured_router.open(service) as session:
        def answer(query: zenoh.Query) -> None:
            asked.append(str(query.key_expr))
            query.reply(query.key_expr, answer_bytes)

        queryable = session.declare_queryable(f"pbd/{CELL}/{service}/cmd/**", answer)
        yield asked
        queryable.undeclare()


@pytest.fixture(scope="module")
def planner_commands(secured_router):
    yield from serving_commands(secured_router, "planner", b"done")


def replies(session: zenoh.Session, key: str) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in session.get(key, timeout=2.0) if r.ok is not None]


def test_the_ui_commands_a_service(secured_router, ui, planner_commands):
    assert wait_until(lambda: replies(ui, f"pbd/{CELL}/planner/cmd/status") == [b"done"], 10.0)


@pytest.mark.parametrize("user", ["plant", "capture", "tracker", "calibrator", "sim", "sim-robot"])
def test_nobody_but_the_ui_commands_a_service(secured_router, ui, planner_commands, user):
    key = f"pbd/{CELL}/planner/cmd/start_demo"
    assert wait_until(lambda: replies(ui, f"pbd/{CELL}/planner/cmd/status") == [b"done"], 10.0)
    with secured_router.open(user) as session:
        assert replies(session, key) == []
    assert key not in planner_commands


def test_the_gateway_may_fetch_plans_but_not_start_demonstrations(secured_router, planner_commands):
    with secured_router.open("robot-gateway") as gateway:
        assert wait_until(lambda: replies(gateway, f"pbd/{CELL}/planner/cmd/get_plan") == [b"done"], 10.0)
        assert replies(gateway, f"pbd/{CELL}/planner/cmd/start_demo") == []
    assert f"pbd/{CELL}/planner/cmd/start_demo" not in planner_commands


# --- reading: exact subscriptions, watchers see everything --------------------------

def test_the_tracker_reads_frames_but_not_the_whole_cell(secured_router):
    frames_key, status_key = f"pbd/{CELL}/capture/frames", f"pbd/{CELL}/capture/status"
    with secured_router.open("tracker") as wide_only, secured_router.open("capture") as capture:
        # A subscription broader than the tracker's rule is denied as a whole.
        wide = Inbox(wide_only, f"pbd/{CELL}/**")
        with secured_router.open("tracker") as tracker:
            frames = Inbox(tracker, frames_key)
            # Subscriptions take a moment to reach the router: repeat until one frame passes.
            assert wait_until(lambda: (capture.put(frames_key, b"f") or True) and frames_key in frames.keys, 10.0)
            capture.put(status_key, b"s")
            capture.put(frames_key, b"last")
            assert wait_until(lambda: frames.keys.count(frames_key) >= 2)
    assert status_key not in frames.keys
    assert wide.keys == []


def test_the_sim_reads_the_robots_tcp_but_not_its_other_keys(secured_router):
    """sim-consume: the simulated Motive follows the robot's tool (the clamped pointer), nothing else."""
    tcp_key, trace_key, frames_key = (f"pbd/{CELL}/sim-robot/tcp", f"pbd/{CELL}/sim-robot/pen_trace",
                                      f"pbd/{CELL}/capture/frames")
    with secured_router.open("sim") as wide_only, secured_router.open("sim") as sim, \
            secured_router.open("sim-robot") as robot, secured_router.open("capture") as capture:
        # Broader than the rule: denied as a whole (on its own session: a session hands whatever
        # reaches it to every subscriber that matches, and the tcp reaches `sim`).
        wide = Inbox(wide_only, f"pbd/{CELL}/sim-robot/**")
        trace = Inbox(sim, trace_key)     # another key of the robot's: denied
        frames = Inbox(sim, frames_key)   # another service's stream: denied
        tcp = Inbox(sim, tcp_key)
        assert wait_until(lambda: (robot.put(tcp_key, b"t") or True) and tcp_key in tcp.keys, 10.0)
        capture.put(frames_key, b"f")
        robot.put(trace_key, b"p")
        robot.put(tcp_key, b"last")
        assert wait_until(lambda: tcp.keys.count(tcp_key) >= 2)
    assert wide.keys == [] and trace.keys == [] and frames.keys == []


def test_the_calibrator_reads_the_robot_state_but_not_the_alarms(secured_router):
    """calibrator-consume: a robot-assisted session's rests come from the robot state, nothing else of the gateway's."""
    state_key, alarms_key = f"pbd/{CELL}/robot-gateway/state", f"pbd/{CELL}/robot-gateway/alarms"
    with secured_router.open("calibrator") as calibrator, secured_router.open("robot-gateway") as gateway:
        alarms = Inbox(calibrator, alarms_key)
        state = Inbox(calibrator, state_key)
        assert wait_until(lambda: (gateway.put(state_key, b"s") or True) and state_key in state.keys, 10.0)
        gateway.put(alarms_key, b"a")
        gateway.put(state_key, b"last")
        assert wait_until(lambda: state.keys.count(state_key) >= 2)
    assert alarms.keys == []


@pytest.fixture(scope="module")
def calibrator_commands(secured_router):
    yield from serving_commands(secured_router, "calibrator", b"plan")


def test_the_gateway_may_fetch_a_session_program_but_not_compute_it(secured_router, calibrator_commands):
    with secured_router.open("robot-gateway") as gateway:
        key = f"pbd/{CELL}/calibrator/cmd/get_session_plan"
        assert wait_until(lambda: replies(gateway, key) == [b"plan"], 10.0)
        assert replies(gateway, f"pbd/{CELL}/calibrator/cmd/compute_robot_session") == []
    assert f"pbd/{CELL}/calibrator/cmd/compute_robot_session" not in calibrator_commands


def test_the_plant_watches_streams_and_health(secured_router):
    with secured_router.open("plant") as plant, secured_router.open("tracker") as tracker:
        inbox = Inbox(plant, f"pbd/{CELL}/**")
        token = tracker.liveliness().declare_token(f"pbd/{CELL}/health/tracker")
        assert wait_until(lambda: (tracker.put(f"pbd/{CELL}/tracker/tip", b"t") or True)
                          and f"pbd/{CELL}/tracker/tip" in inbox.keys, 10.0)
        assert wait_until(lambda: any(r.ok for r in plant.liveliness().get(f"pbd/{CELL}/health/tracker",
                                                                             timeout=2.0)))
        token.undeclare()


# --- the healthcheck works with each service's own credentials, and only for itself -----

def health(secured_router, user: str, service: str) -> int:
    env = {**secured_router.env(user)}
    return subprocess.run([sys.executable, "-m", "pbdcell", "health", service, "--timeout", "3", "-q"],
                          env=env, capture_output=True).returncode


def test_health_probe_sees_its_own_token_only(secured_router):
    with secured_router.open("calibrator") as calibrator:
        token = calibrator.liveliness().declare_token(f"pbd/{CELL}/health/calibrator")
        assert health(secured_router, "calibrator", "calibrator") == 0
        assert health(secured_router, "plant", "calibrator") == 0
        # capture may not ask about the calibrator: refused queries find nothing.
        assert health(secured_router, "capture", "calibrator") == 1
        token.undeclare()
    assert wait_until(lambda: health(secured_router, "plant", "calibrator") == 1, 10.0)


def test_health_probe_fails_cleanly_without_a_router_or_with_a_wildcard(secured_router):
    from tests.conftest import free_port

    env = {**secured_router.env("plant"), "PBD_ZENOH_CONNECT": f"tcp/127.0.0.1:{free_port()}"}
    nobody = subprocess.run([sys.executable, "-m", "pbdcell", "health", "capture", "--timeout", "1"],
                            env=env, capture_output=True, text=True)
    assert nobody.returncode == 1 and "cannot reach the router" in nobody.stderr
    with secured_router.open("tracker") as tracker:
        token = tracker.liveliness().declare_token(f"pbd/{CELL}/health/tracker")
        # `*` would match the tracker's token and call some other service healthy.
        wildcard = subprocess.run([sys.executable, "-m", "pbdcell", "health", "*", "--timeout", "2"],
                                  env=secured_router.env("plant"), capture_output=True, text=True)
        assert wildcard.returncode == 1 and "not a service name" in wildcard.stderr
        token.undeclare()


def test_every_latched_topic_may_be_read_by_the_ui_and_the_plant():
    """The router's read-latched rule lists exactly the contract's latched topics."""
    import re

    from pbdcell.bus.contract import TOPICS
    from tests.conftest import REPO

    config = (REPO / "docker" / "router" / "cell-router.json5").read_text()
    rule = config[config.index('id: "read-latched"'):]
    listed = set(re.findall(r'"(pbd/[^"]+)"', rule[:rule.index("}")]))
    assert listed == {t.key.format(cell="*") for t in TOPICS.values() if t.latched}

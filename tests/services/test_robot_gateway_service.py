"""Planner -> robot gateway -> simulated controller over real FTP and TCP, with the interlock."""
import json
import time

import numpy as np
import pytest

from pbdcell import seams
from pbdcell.bus.contract import PEN_TRACE, ROBOT_STATE, TOPICS
from pbdcell.bus.service import request
from pbdcell.form_error import planned_seam_paths
from pbdcell.planning.synthetic import DemoScript, render
from pbdcell.storage.demonstrations import DemonstrationStore
from tests.conftest import free_port
from tests.services.liveliness import wait_alive


def stored_demonstration(db_path) -> str:
    """A demonstration of an S seam on the plate (user z = 0), written as the planner would have."""
    path = seams.s_seam(start=(-150.0, -100.0, 0.0))
    script = DemoScript(start=(-150.0, -150.0, 120.0), seed=3).demonstrate(path)
    demo = render(script, seed=3)
    store = DemonstrationStore(db_path)
    frame = {"calibration_id": "cal-test", "origin_mocap_mm": demo.origin_mocap_mm.tolist(),
             "R_mocap_from_user": demo.R_mocap_from_user.tolist()}
    demo_id = store.start("tester", "cal-test", frame)
    finite = np.isfinite(demo.tip_mocap_mm).all(axis=1)
    rows = [(float(t), *map(float, p), i) for i, (t, p) in enumerate(zip(demo.t_s[finite], demo.tip_mocap_mm[finite]))]
    store.append(demo_id, 0, rows)
    store.finish(demo_id)
    store.db.close()
    return demo_id


def ok(reply):
    assert reply["ok"], reply["error"]
    return reply["result"]


def robot_state(session) -> dict:
    for reply in session.get(TOPICS["robot_state"].key_for("test"), timeout=2.0):
        if reply.ok is not None:
            return ROBOT_STATE.decode(reply.ok.payload.to_bytes())
    raise AssertionError("no robot state")


def pen_trace(session) -> dict:
    for reply in session.get(TOPICS["pen_trace"].key_for("test"), timeout=2.0):
        if reply.ok is not None:
            return PEN_TRACE.decode(reply.ok.payload.to_bytes())
    raise AssertionError("no pen trace on the bus")


def wait_state(session, wanted, timeout_s=60.0) -> dict:
    deadline, state = time.monotonic() + timeout_s, None
    while time.monotonic() < deadline:
        try:
            state = robot_state(session)
        except AssertionError:  # a gateway starting: its token comes before its latched state
            time.sleep(0.1)
            continue
        if state["state"] in wanted:
            return state
        time.sleep(0.1)
    raise AssertionError(f"robot state never became {wanted}: {state}")


@pytest.fixture(params=["c5g", "c4g"])
def controller_kind(request):
    return request.param


@pytest.fixture
def cell(controller_kind, processes, bus_session, tmp_path):
    """sim-robot running pdl2/ with the C5G or the C4G pbd_net, the planner and the gateway; the robot
    backend of both is chosen in their settings (the environment for sim-robot, an option for the gateway)."""
    ftp_port, tcp_port = free_port(), free_port()
    demo_id = stored_demonstration(tmp_path / "planner.sqlite")
    trace = tmp_path / "trace.json"
    sim = processes.start("sim-robot", "sim-robot", "--ftp-port", str(ftp_port), "--tcp-port", str(tcp_port),
                          "--root", str(tmp_path / "ud"), "--time-scale", "0", "--trace-out", str(trace),
                          "--controller", controller_kind, env={"PBD_SIM_ROBOT_ROBOT_BACKEND": "comau-pdl2"})
    processes.start("planner", "planner", "--db-path", str(tmp_path / "planner.sqlite"))
    gateway_args = ("robot-gateway", "--robot-backend", "comau-pdl2", "--ftp-port", str(ftp_port), "--tcp-port", str(tcp_port),
                    "--db-path", str(tmp_path / "gateway.sqlite"))
    gateway = processes.start("robot-gateway", *gateway_args)
    wait_alive(bus_session, "planner")
    wait_alive(bus_session, "robot-gateway")
    plan = ok(request(bus_session, "test", "planner", "plan", {"demonstration_id": demo_id}))
    return {"plan": plan, "sim": sim, "trace": trace, "gateway": gateway, "gateway_args": gateway_args}


@pytest.mark.parametrize("transport", ["socket", "ftp"])
def test_a_plan_runs_on_the_simulated_controller_only_when_clear_and_armed(cell, processes, bus_session, transport):
    gateway = lambda name, args=None: request(bus_session, "test", "robot-gateway", name, args, operator="tester")
    loaded = ok(gateway("load_plan", {"plan_id": cell["plan"]["plan_id"], "transport": transport}))
    assert robot_state(bus_session)["state"] == "loaded"

    refused = gateway("start")
    assert not refused["ok"] and "cell not declared clear" in refused["error"]
    ok(gateway("declare_clear", {"clear": True}))
    assert "not armed" in gateway("start")["error"]
    ok(gateway("arm"))
    ok(gateway("start"))
    final = wait_state(bus_session, ("done", "error", "halted"))
    assert final["state"] == "done", final
    assert final["executed"] == final["count"] == loaded["moves"]
    # Every run needs arming again, and declaring the cell clear again: the clearance ends with the run
    # (the gateway says so right after "done").
    deadline = time.monotonic() + 10
    while robot_state(bus_session)["cell_clear"] and time.monotonic() < deadline:
        time.sleep(0.1)
    after = robot_state(bus_session)
    assert after["armed"] is False and after["cell_clear"] is False

    runs = ok(gateway("runs"))
    assert runs[0]["outcome"] == "done" and runs[0]["operator"] == "tester"
    events = [e["state"] for e in ok(gateway("run_events", {"id": runs[0]["id"]}))]
    assert events[:4] == ["loaded", "cell_clear", "armed", "start"]
    assert events[-2:] == ["done", "clearance ended with the run"]

    # The controller's pen trace (on the bus, and in its file) follows the plan's geometry: the simulator is exact.
    stored = ok(request(bus_session, "test", "planner", "get_plan", {"id": cell["plan"]["plan_id"]}))
    planned = planned_seam_paths(stored["plan"])["seam-1"]
    on_bus = pen_trace(bus_session)
    assert on_bus["moves"] == loaded["moves"]
    processes.stop(cell["sim"])
    trace = json.loads(cell["trace"].read_text())
    in_file = np.array(trace["p_mm"])[np.array(trace["process"], dtype=bool)]
    for pen in (np.array(on_bus["points_mm"]), in_file):
        assert len(pen) > 100
        assert planned.distance_to(pen).max() < 0.01


def wait_stored_trace(session, run_id, timeout_s=10.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        reply = request(session, "test", "robot-gateway", "pen_trace", {"id": run_id})
        if reply["ok"]:
            return reply["result"]
        time.sleep(0.2)
    raise AssertionError(f"the gateway stored no pen trace for {run_id}: {reply['error']}")


@pytest.mark.parametrize("controller_kind", ["c5g"])
def test_runs_traces_and_the_clearance_survive_a_gateway_restart(cell, processes, bus_session):
    gateway = lambda name, args=None: ok(request(bus_session, "test", "robot-gateway", name, args, operator="tester"))
    plan_id = cell["plan"]["plan_id"]
    first = gateway("load_plan", {"plan_id": plan_id})
    gateway("declare_clear", {"clear": True})
    gateway("arm")
    gateway("start")
    assert wait_state(bus_session, ("done", "error", "halted"))["state"] == "done"
    trace = wait_stored_trace(bus_session, first["run_id"])
    assert trace["moves"] == first["moves"] and len(trace["points_mm"]) > 100

    # A second run, loaded and declared clear, then the gateway goes away and comes back.
    # (slower: another plan for the controller, which would otherwise resume the finished one at its end)
    second = gateway("load_plan", {"plan_id": plan_id, "speed_percent": 50})
    gateway("declare_clear", {"clear": True})
    gateway("arm")
    processes.stop(cell["gateway"])
    processes.start("robot-gateway-again", *cell["gateway_args"])
    wait_alive(bus_session, "robot-gateway")
    state = wait_state(bus_session, ("loaded",))
    assert state["run_id"] == second["run_id"] and state["plan_id"] == plan_id
    assert state["cell_clear"] is True       # declared for this run, which has not moved yet
    assert state["armed"] is False           # arming is never resumed
    assert [r["id"] for r in gateway("runs")] == [second["run_id"], first["run_id"]]
    assert gateway("pen_trace", {"id": first["run_id"]})["points_mm"] == trace["points_mm"]
    assert gateway("pen_trace")["run_id"] == first["run_id"]   # the newest stored trace

    # The resumed run goes to the end, and its clearance ends with it.
    gateway("arm")
    gateway("start")
    done = wait_state(bus_session, ("done", "error", "halted"))
    assert done["state"] == "done" and done["run_id"] == second["run_id"], done
    assert wait_stored_trace(bus_session, second["run_id"])["moves"] == second["moves"]
    deadline = time.monotonic() + 10
    while robot_state(bus_session)["cell_clear"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert robot_state(bus_session)["cell_clear"] is False


def test_a_stop_halts_the_run(cell, bus_session):
    gateway = lambda name, args=None: ok(request(bus_session, "test", "robot-gateway", name, args))
    gateway("load_plan", {"plan_id": cell["plan"]["plan_id"]})
    gateway("declare_clear", {"clear": True})
    gateway("stop")
    assert not request(bus_session, "test", "robot-gateway", "start")["ok"]  # a latched stop
    gateway("arm")  # arming again clears the stop
    gateway("start")
    wait_state(bus_session, ("done", "halted", "error"))


def test_plans_that_break_the_limits_are_refused_with_the_move_and_reason(processes, bus_session, tmp_path):
    demo_id = stored_demonstration(tmp_path / "planner.sqlite")
    processes.start("planner", "planner", "--db-path", str(tmp_path / "planner.sqlite"))
    processes.start("robot-gateway", "robot-gateway", "--db-path", str(tmp_path / "gateway.sqlite"),
                    env={"PBD_ROBOT_GATEWAY_WORKSPACE_MAX_MM": "0,400,400",
                         "PBD_ROBOT_GATEWAY_MAX_PROCESS_SPEED_MM_S": "5"})
    wait_alive(bus_session, "planner")
    wait_alive(bus_session, "robot-gateway")
    plan = ok(request(bus_session, "test", "planner", "plan", {"demonstration_id": demo_id}))
    checked = ok(request(bus_session, "test", "robot-gateway", "check_plan", {"plan_id": plan["plan_id"]}))
    reasons = " ".join(f"{r['rule']} {r['reason']}" for r in checked["refusals"])
    assert "workspace" in reasons and "speed" in reasons
    assert all(isinstance(r["move"], int) for r in checked["refusals"])
    refused = request(bus_session, "test", "robot-gateway", "load_plan", {"plan_id": plan["plan_id"]})
    assert not refused["ok"] and "refused" in refused["error"] and "move" in refused["error"]
    assert robot_state(bus_session)["state"] == "error"


def robot_alarms(session) -> dict:
    from pbdcell.bus.contract import ROBOT_ALARMS
    for reply in session.get(TOPICS["robot_alarms"].key_for("test"), timeout=2.0):
        if reply.ok is not None:
            return ROBOT_ALARMS.decode(reply.ok.payload.to_bytes())
    raise AssertionError("no alarm log on the bus")


def wait_for(session, what, timeout_s=30.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        state = robot_state(session)
        if what(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"robot state never matched: {state}")


def linear_speeds(trace: dict, plan: dict) -> dict[int, float]:
    """Executed speed / planned speed of each linear move of the simulator's trace (its own clock)."""
    t, p, seq = np.array(trace["t_s"]), np.array(trace["p_mm"]), np.array(trace["seq"])
    ratios = {}
    for k, move in enumerate(plan["moves"], start=1):
        rows = np.flatnonzero(seq == k)
        if move["type"] != "linear" or len(rows) < 3:
            continue
        step = np.linalg.norm(np.diff(p[rows], axis=0), axis=1) / np.diff(t[rows])
        ratios[k] = float(np.median(step)) / move["speed_mm_s"]
    return ratios


@pytest.mark.parametrize("controller_kind", ["c5g"])
def test_single_step_runs_one_move_per_step_with_the_torch_off_and_the_override_applies(cell, processes, bus_session):
    gateway = lambda name, args=None: request(bus_session, "test", "robot-gateway", name, args, operator="tester")
    refused = gateway("load_plan", {"plan_id": cell["plan"]["plan_id"], "step_mode": True, "transport": "ftp"})
    assert not refused["ok"] and "socket" in refused["error"]
    loaded = ok(gateway("load_plan", {"plan_id": cell["plan"]["plan_id"], "step_mode": True}))
    assert loaded["step_mode"] and loaded["dry_run"]
    ok(gateway("declare_clear", {"clear": True}))
    ok(gateway("arm"))
    assert not gateway("step")["ok"]                       # not running yet
    ok(gateway("start"))
    count = loaded["moves"]
    for k in range(1, count + 1):
        state = wait_for(bus_session, lambda s, k=k: s.get("step_waiting") == k or s["state"] in FINAL)
        # The arm waits at move k's gate: exactly k - 1 moves executed, nothing more without a Step.
        assert state["step_waiting"] == k and state["executed"] == k - 1, state
        if k == 3:
            ok(gateway("set_override", {"percent": 40}))
            assert robot_state(bus_session)["override_percent"] == 40
        ok(gateway("step"))
        wait_for(bus_session, lambda s, k=k: s["executed"] >= k or s["state"] in FINAL)
    final = wait_state(bus_session, FINAL)
    assert final["state"] == "done" and final["executed"] == count
    assert pen_trace(bus_session)["points_mm"] == []      # torch off in single step
    stored = ok(request(bus_session, "test", "planner", "get_plan", {"id": cell["plan"]["plan_id"]}))
    processes.stop(cell["sim"])
    ratios = linear_speeds(json.loads(cell["trace"].read_text()), stored["plan"])
    before, after = [r for k, r in ratios.items() if k < 3], [r for k, r in ratios.items() if k >= 3]
    assert before and after
    assert np.allclose(before, 1.0, atol=0.02) and np.allclose(after, 0.4, atol=0.02), ratios
    kinds = [e["kind"] for e in robot_alarms(bus_session)["entries"]]
    assert kinds.count("step") == count and "speed_override" in kinds and "run_finished" in kinds


FINAL = ("done", "halted", "error")


def state_changes(session):
    """Every robot state the gateway publishes, with its arrival time (the test's clock)."""
    seen = []
    subscriber = session.declare_subscriber(TOPICS["robot_state"].key_for("test"), lambda sample: seen.append(
        (time.monotonic(), ROBOT_STATE.decode(sample.payload.to_bytes()))))
    return seen, subscriber


@pytest.mark.parametrize("controller_kind", ["c5g"])
def test_a_parked_run_rests_at_each_move_and_releases_the_next_itself(cell, processes, bus_session):
    gateway = lambda name, args=None: request(bus_session, "test", "robot-gateway", name, args, operator="tester")
    plan_id = cell["plan"]["plan_id"]
    for bad in (0, -1, 61, "1", True):
        refused = gateway("load_plan", {"plan_id": plan_id, "park_s": bad})
        assert not refused["ok"] and "park_s" in refused["error"], bad
    assert "socket" in gateway("load_plan", {"plan_id": plan_id, "park_s": 0.3, "transport": "ftp"})["error"]
    loaded = ok(gateway("load_plan", {"plan_id": plan_id, "park_s": 0.3}))
    assert loaded["park_s"] == 0.3 and loaded["step_mode"] and loaded["dry_run"]
    assert robot_state(bus_session)["park_s"] == 0.3
    seen, subscriber = state_changes(bus_session)
    ok(gateway("declare_clear", {"clear": True}))
    ok(gateway("arm"))
    ok(gateway("start"))                                   # nobody presses Step
    final = wait_state(bus_session, FINAL)
    subscriber.undeclare()
    assert final["state"] == "done" and final["executed"] == final["count"] == loaded["moves"]
    # Move k rests from the state saying "k executed, k + 1 waiting" until k + 1 executes.
    for k in range(1, loaded["moves"]):
        rest = [t for t, s in seen if s["executed"] == k and s.get("step_waiting") == k + 1]
        moved = [t for t, s in seen if s["executed"] == k + 1]
        assert rest and moved, k
        assert moved[0] - rest[0] >= 0.28, (k, moved[0] - rest[0])


@pytest.mark.parametrize("controller_kind", ["c5g"])
def test_stop_during_a_park_ends_the_run_and_nothing_is_released_after_it(cell, processes, bus_session):
    gateway = lambda name, args=None: request(bus_session, "test", "robot-gateway", name, args, operator="tester")
    loaded = ok(gateway("load_plan", {"plan_id": cell["plan"]["plan_id"], "park_s": 2.0}))
    ok(gateway("declare_clear", {"clear": True}))
    ok(gateway("arm"))
    ok(gateway("start"))
    wait_for(bus_session, lambda s: s.get("step_waiting") == 2 or s["state"] in FINAL)
    ok(gateway("stop"))
    final = wait_state(bus_session, FINAL)
    assert final["state"] == "halted" and final["executed"] == 1, final
    time.sleep(2.5)                                        # the park's timer has run out by now
    after = robot_state(bus_session)
    assert after["state"] == "halted" and after["executed"] == 1 and loaded["moves"] > 2


def test_alarms_are_logged_acknowledged_by_operators_and_survive_a_restart(processes, bus_session, tmp_path):
    db = tmp_path / "gateway.sqlite"
    gw = processes.start("robot-gateway", "robot-gateway", "--db-path", str(db), "--alarm-log-size", "10")
    wait_alive(bus_session, "robot-gateway")
    gateway = lambda name, args=None, who="tester": request(bus_session, "test", "robot-gateway", name, args,
                                                             operator=who)
    assert not gateway("start")["ok"]                      # nothing loaded: refused, an alarm
    ok(gateway("declare_clear", {"clear": True}))          # an event
    log = robot_alarms(bus_session)
    alarm = next(e for e in log["entries"] if e["severity"] == "alarm")
    assert alarm["kind"] == "refused" and "start refused" in alarm["message"] and alarm["operator"] == "tester"
    assert log["open_alarms"] == 1 and robot_state(bus_session)["open_alarms"] == 1
    event = next(e for e in log["entries"] if e["severity"] == "event")
    assert not gateway("acknowledge", {"id": event["id"]})["ok"]      # events need no acknowledging
    assert not gateway("acknowledge", {"id": 9999})["ok"]
    assert not gateway("acknowledge", {"id": alarm["id"]}, who=None)["ok"]   # nobody logged in
    acked = ok(gateway("acknowledge", {"id": alarm["id"]}, who="ann"))
    assert acked["acknowledged_by"] == "ann" and acked["acknowledged_time_ns"] >= alarm["time_ns"]
    assert robot_alarms(bus_session)["open_alarms"] == 0
    assert not gateway("arm")["ok"]                        # a second alarm, left open
    processes.stop(gw)
    processes.start("robot-gateway", "robot-gateway", "--db-path", str(db), "--alarm-log-size", "10")
    wait_alive(bus_session, "robot-gateway")
    time.sleep(0.5)
    after = robot_alarms(bus_session)
    assert after["open_alarms"] == 1 and any(e["id"] == alarm["id"] and e["acknowledged_by"] == "ann"
                                              for e in after["entries"])
    for _ in range(30):                                    # the log stays bounded
        ok(gateway("declare_clear", {"clear": True}))
    bounded = robot_alarms(bus_session)
    # The newest ten, and the open alarm older than them: it stays until acknowledged.
    assert bounded["size"] == 11 and bounded["open_alarms"] == 1
    assert any(e["severity"] == "alarm" and e["acknowledged_by"] is None for e in bounded["entries"])


def test_a_program_paused_on_the_controller_raises_an_alarm_and_stop_ends_the_run(processes, bus_session, tmp_path):
    """A motion alarm pauses the resident program at move 3 with its link open: the gateway logs that the
    controller went silent (after the plan's bound for that move) and a Stop ends the run, unconfirmed."""
    ftp_port, tcp_port = free_port(), free_port()
    demo_id = stored_demonstration(tmp_path / "planner.sqlite")
    processes.start("sim-robot", "sim-robot", "--ftp-port", str(ftp_port), "--tcp-port", str(tcp_port),
                    "--root", str(tmp_path / "ud"), "--time-scale", "0", "--motion-alarm-at-move", "3")
    processes.start("planner", "planner", "--db-path", str(tmp_path / "planner.sqlite"))
    processes.start("robot-gateway", "robot-gateway", "--ftp-port", str(ftp_port), "--tcp-port", str(tcp_port),
                    "--db-path", str(tmp_path / "gateway.sqlite"))
    wait_alive(bus_session, "planner")
    wait_alive(bus_session, "robot-gateway")
    plan = ok(request(bus_session, "test", "planner", "plan", {"demonstration_id": demo_id}))
    gateway = lambda name, args=None: ok(request(bus_session, "test", "robot-gateway", name, args, operator="tester"))
    gateway("load_plan", {"plan_id": plan["plan_id"]})
    gateway("declare_clear", {"clear": True})
    gateway("arm")
    gateway("start")
    deadline, silent = time.monotonic() + 90, None
    while silent is None and time.monotonic() < deadline:
        silent = next((e for e in robot_alarms(bus_session)["entries"] if e["kind"] == "controller_silent"), None)
        time.sleep(0.2)
    assert silent is not None, robot_alarms(bus_session)
    assert "move 3" in silent["message"] and "see the teach pendant" in silent["message"]
    state = robot_state(bus_session)
    assert state["state"] == "running" and state["executed"] == 2    # still waiting: the arm may only be slow
    gateway("stop")
    final = wait_state(bus_session, ("done", "halted", "error"), timeout_s=30)
    assert final["state"] == "halted" and final["reason"].startswith("stop not confirmed")
    unconfirmed = [e for e in robot_alarms(bus_session)["entries"] if e["kind"] == "stop_unconfirmed"]
    assert unconfirmed and unconfirmed[0]["severity"] == "alarm"

"""The JSON API against a real router, the real calibrator and planner, and `pbdcell ui` itself."""
import json
import time

import httpx
import pytest

from pbdcell_ui.actions import CHANGES, READS
from tests.ui.uicell import OPERATOR, PASSWORD, TEACHER, TEACHER_PASSWORD, start_ui, wait_for_health


@pytest.fixture(scope="module")
def ui(ui_cell):
    processes, directory = ui_cell.processes, ui_cell.directory
    processes.start("calibrator", "calibrator", "--db-path", str(directory / "calibrator.sqlite"))
    processes.start("planner", "planner", "--db-path", str(directory / "planner.sqlite"))
    reports = directory / "qualify" / "run-1"
    reports.mkdir(parents=True)
    (reports / "calibration.json").write_text(json.dumps({"trials": 3, "files": {"rms3d": "hist.png"},
                                                          "trial_errors": {"rms3d": [1.0] * 1000}}))
    (reports / "hist.png").write_bytes(PNG)
    (reports / "secret.png").write_bytes(PNG)
    full = directory / "qualify" / "full-1"  # the shape `pbdcell qualify --simulated --out` writes
    full.mkdir(parents=True)
    (full / "report.json").write_text(json.dumps({"title": "t", "plots": {"tip:density": "tip_density.png"},
                                                  "budget": [BUDGET_ROW], "side_by_side": [], "stages": {"tip": {}}}))
    (full / "tip_density.png").write_bytes(PNG)
    (full / "report.html").write_text("<html><body>qualification</body></html>")
    (directory / "qualify" / "torn").mkdir()  # a report cut short by a full disk: named, hides nothing
    (directory / "qualify" / "torn" / "report.json").write_text('{"title": "t", "budget": [')
    base = start_ui(processes, directory, "--session-ttl-s", "3", "--qualify-dir", str(directory / "qualify"))
    wait_for_health(base, ("calibrator", "planner", "ui"))
    return base


@pytest.fixture
def processes(ui_cell):
    return ui_cell.processes


PNG = b"\x89PNG\r\n\x1a\n" + bytes(16)
BUDGET_ROW = {"stage": "<b>CMM of the pointer", "published_mm": 0.01, "measured_mm": None, "samples": None,
              "status": "unknown", "how": "datasheet"}


def logged_in(base: str, operator: str = OPERATOR, password: str = PASSWORD) -> httpx.Client:
    client = httpx.Client(base_url=base, timeout=15.0)
    reply = client.post("/api/login", json={"operator": operator, "password": password})
    assert reply.status_code == 200, reply.text
    client.headers["X-CSRF-Token"] = reply.json()["csrf_token"]
    return client


def test_openapi_documents_every_action_and_page_is_served(ui):
    schema = httpx.get(f"{ui}/openapi.json").json()
    for action in CHANGES:
        body = schema["paths"][f"/api/cmd/{action.service}/{action.command}"]["post"]
        assert body["summary"] == action.summary
    for action in READS:
        assert "get" in schema["paths"][f"/api/{action.service}/{action.command}"]
    start = schema["paths"]["/api/cmd/robot-gateway/start"]["post"]
    assert "role run" in start["description"]
    plan = schema["components"]["schemas"]["PlanArgs"]["properties"]
    assert {"tolerance_mm", "work_angle_deg", "travel_angle_deg", "weld_speed_mm_s"} <= set(plan)
    page = httpx.get(f"{ui}/")
    assert page.status_code == 200 and "<title>pbdcell</title>" in page.text
    assert httpx.get(f"{ui}/static/js/main.js").headers["content-type"].startswith("text/javascript")


def test_watching_needs_no_login_but_changing_does(ui):
    state = httpx.get(f"{ui}/api/state").json()
    assert state["cell_id"] == "test" and state["operator"] is None
    assert httpx.get(f"{ui}/api/calibrator/history").json() == {"result": []}
    refused = httpx.post(f"{ui}/api/cmd/planner/start_demo", json={})
    assert refused.status_code == 401 and "log in" in refused.json()["error"]


def test_login_sets_strict_cookies_and_refuses_wrong_passwords(ui):
    wrong = httpx.post(f"{ui}/api/login", json={"operator": OPERATOR, "password": "guess"})
    assert wrong.status_code == 401 and wrong.json() == {"error": "wrong operator name or password"}
    reply = httpx.post(f"{ui}/api/login", json={"operator": OPERATOR, "password": PASSWORD})
    cookies = reply.headers.get_list("set-cookie")
    session = next(c for c in cookies if c.startswith("pbd_session="))
    csrf = next(c for c in cookies if c.startswith("pbd_csrf="))
    assert "HttpOnly" in session and "SameSite=strict" in session
    assert "HttpOnly" not in csrf and "SameSite=strict" in csrf
    assert "secure" not in (session + csrf).lower()  # plain HTTP: a Secure cookie would never come back
    assert reply.json()["csrf_token"] in csrf
    assert reply.json()["role"] == "run"  # an account without a role may do everything


def test_password_guessing_slows_the_address_but_never_locks_the_right_password_out(ui):
    guess = lambda: httpx.post(f"{ui}/api/login", json={"operator": OPERATOR, "password": "guess"})
    answers = [guess() for _ in range(7)]
    statuses = [a.status_code for a in answers]
    assert 401 in statuses and statuses[-1] == 429, statuses   # a few free tries, then waits
    throttled = answers[-1]
    assert "too many failed logins from this address" in throttled.json()["error"]
    assert 0 < int(throttled.headers["Retry-After"]) <= 60
    # The name is not locked: once the address's short wait is over, the right password works at once.
    time.sleep(int(throttled.headers["Retry-After"]))
    assert httpx.post(f"{ui}/api/login", json={"operator": OPERATOR, "password": PASSWORD}).status_code == 200
    assert guess().status_code == 401   # the success forgot the address's failures


def test_a_change_without_the_csrf_token_is_refused(ui):
    client = logged_in(ui)
    del client.headers["X-CSRF-Token"]
    assert client.post("/api/cmd/planner/start_demo", json={}).status_code == 403
    client.headers["X-CSRF-Token"] = "forged"
    assert client.post("/api/cmd/planner/start_demo", json={}).status_code == 403


def test_commands_reach_the_services_with_the_operator(ui, processes):
    client = logged_in(ui)
    started = client.post("/api/cmd/planner/start_demo", json={})
    assert started.status_code == 200, started.text
    demo_id = started.json()["result"]["demonstration_id"]
    stopped = client.post("/api/cmd/planner/stop_demo", json={}).json()["result"]
    assert stopped["id"] == demo_id
    demos = client.get("/api/planner/list_demos").json()["result"]
    assert [d["operator"] for d in demos if d["id"] == demo_id] == [OPERATOR]
    assert client.post("/api/cmd/calibrator/start_edge", json={"edge": "x"}).json()["result"]["buffer"]
    assert client.post("/api/cmd/calibrator/stop_edge", json={}).status_code == 200
    logged = [json.loads(line) for line in processes.log("ui").splitlines() if line.startswith("{")]
    commands = [(e["to"], e["command"], e["operator"]) for e in logged if e["msg"] == "command"]
    assert ("planner", "start_demo", OPERATOR) in commands and ("calibrator", "start_edge", OPERATOR) in commands
    assert '"operator": "alice"' in processes.log("planner")


def test_a_teach_operator_teaches_and_may_stop_the_robot_but_not_make_it_move(ui, processes):
    client = logged_in(ui, TEACHER, TEACHER_PASSWORD)
    me = client.get("/api/me").json()
    assert (me["operator"], me["role"]) == (TEACHER, "teach")
    assert client.post("/api/cmd/calibrator/start_edge", json={"edge": "x"}).status_code == 200
    assert client.post("/api/cmd/calibrator/stop_edge", json={}).status_code == 200
    assert client.post("/api/cmd/planner/start_demo", json={}).status_code == 200
    assert client.post("/api/cmd/planner/stop_demo", json={}).status_code == 200
    for command, body in (("load_plan", {"plan_id": "p"}), ("declare_clear", {"clear": True}), ("arm", {}),
                          ("start", {})):
        refused = client.post(f"/api/cmd/robot-gateway/{command}", json=body)
        assert refused.status_code == 403, refused.text
        assert refused.json()["error"] == f"robot-gateway {command} needs role run; {TEACHER} has role teach"
    # Making the cell safer needs no more than teach: these reach the gateway (absent here: 503).
    for command in ("stop", "disarm"):
        assert client.post(f"/api/cmd/robot-gateway/{command}", json={}).status_code == 503
    assert logged_in(ui).post("/api/cmd/robot-gateway/start", json={}).status_code == 503  # role run: let through
    logged = [json.loads(line) for line in processes.log("ui").splitlines() if line.startswith("{")]
    assert any(e["msg"] == "command refused by role" and e["operator"] == TEACHER for e in logged)


@pytest.mark.parametrize("path, body, status, message", [
    ("/api/cmd/calibrator/start_edge", {"edge": "q"}, 422, "body.edge"),
    ("/api/cmd/calibrator/start_edge", {"edge": "x", "speed": 3}, 422, "body.speed"),
    ("/api/cmd/planner/plan", {"demonstration_id": "d", "tolerance_mm": -1}, 422, "body.tolerance_mm"),
    ("/api/cmd/planner/plan", {"demonstration_id": "no-such-demo"}, 409, "planner plan"),
    ("/api/cmd/calibrator/compute", {}, 409, "calibrator compute"),
    ("/api/cmd/calibrator/make_current", {"id": "nope"}, 409, "calibrator make_current"),
])
def test_bad_requests_get_clear_json_answers(ui, path, body, status, message):
    reply = logged_in(ui).post(path, json=body)
    assert reply.status_code == status, reply.text
    assert message in reply.json()["error"]
    assert "Traceback" not in reply.text


def test_bad_reads_and_unknown_paths_are_json_too(ui):
    missing = httpx.get(f"{ui}/api/planner/get_plan", params={"id": "no-plan"})
    assert missing.status_code == 409 and "planner get_plan" in missing.json()["error"]
    assert httpx.get(f"{ui}/api/planner/get_plan").status_code == 422
    assert httpx.get(f"{ui}/api/planner/program", params={"id": "no-plan"}).status_code == 409
    assert httpx.get(f"{ui}/api/nothing-here").json() == {"error": "Not Found"}
    not_json = httpx.post(f"{ui}/api/login", content=b"operator=alice", headers={"content-type": "text/plain"})
    assert not_json.status_code == 422 and "error" in not_json.json()


def test_the_form_error_of_a_run_needs_a_pen_trace_first(ui):
    answer = httpx.get(f"{ui}/api/run/form-error")
    assert answer.status_code == 404 and "no run has left a pen trace" in answer.json()["error"]


def test_a_command_to_a_service_that_is_not_running_is_503(ui):
    """This module's cell has no robot-gateway."""
    reply = logged_in(ui).post("/api/cmd/robot-gateway/arm", json={})
    assert reply.status_code == 503 and "robot-gateway" in reply.json()["error"]


def test_qualify_reports_and_only_their_named_plots_are_served(ui):
    answer = httpx.get(f"{ui}/api/qualify").json()
    full, report = sorted(answer["reports"], key=lambda r: r["dir"])
    (torn,) = answer["unreadable"]
    assert (torn["subject"], torn["dir"]) == ("report", "torn") and torn["error"].startswith("report.json: ")
    assert httpx.get(f"{ui}/api/qualify/html", params={"dir": "torn"}).status_code == 404
    assert (report["subject"], report["dir"], report["plots"]) == ("calibration", "run-1", ["hist.png"])
    assert (full["subject"], full["plots"], full["html"]) == ("report", ["tip_density.png"], True)
    assert "stages" not in full["summary"] and full["table"].startswith("| stage")
    # the Qualify page shows the report's own summary tables, every value from the file escaped
    assert "<table>" in full["tables_html"] and "&lt;b&gt;CMM" in full["tables_html"]
    assert "<b>" not in full["tables_html"] and report["tables_html"] is None
    html = httpx.get(f"{ui}/api/qualify/html", params={"dir": "full-1"})
    assert html.status_code == 200 and "qualification" in html.text
    assert httpx.get(f"{ui}/api/qualify/html", params={"dir": "run-1"}).status_code == 404
    assert httpx.get(f"{ui}/api/qualify/plot", params={"dir": "full-1", "name": "tip_density.png"}).status_code == 200
    assert "trial_errors" not in report["summary"]  # thousands of numbers stay on the server
    plot = httpx.get(f"{ui}/api/qualify/plot", params={"dir": "run-1", "name": "hist.png"})
    assert plot.status_code == 200 and plot.content == PNG
    for params in ({"dir": "run-1", "name": "secret.png"}, {"dir": "..", "name": "hist.png"},
                   {"dir": "run-1", "name": "../run-1/hist.png"}):
        refused = httpx.get(f"{ui}/api/qualify/plot", params=params)
        assert refused.status_code == 404 and "names a plot" in refused.json()["error"]


def test_sessions_expire(ui):
    client = logged_in(ui)  # the UI runs with --session-ttl-s 3
    assert client.get("/api/me").json()["operator"] == OPERATOR
    time.sleep(3.2)
    assert client.get("/api/me").json()["operator"] is None
    assert client.post("/api/cmd/planner/start_demo", json={}).status_code == 401


def test_events_stream_starts_with_a_snapshot_and_carries_health(ui, processes):
    """Last in the module: it stops the planner."""
    previous, health = "", {}
    with httpx.stream("GET", f"{ui}/api/events", timeout=10.0) as stream:
        lines = stream.iter_lines()
        assert next(lines) == "event: snapshot"
        snapshot = json.loads(next(lines).removeprefix("data: "))
        assert snapshot["health"]["planner"] is True and snapshot["health"]["ui"] is True
        processes.stop(next(proc for name, proc, _ in processes.children if name == "planner"))
        for line in lines:
            if line.startswith("data: ") and previous == "event: health":
                health = json.loads(line.removeprefix("data: "))
                if health.get("planner") is False:
                    break
            previous = line
    assert health["calibrator"] is True

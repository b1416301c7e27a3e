"""Refusals are never silent: the router logs refused logins and denials, clients say what happened."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
import zenoh

from pbdcell.bus.service import request
from pbdcell.errors import PbdError
from tests.acl.conftest import CELL, wait_until


def router_reports(secured_router, msg: str) -> list[dict]:
    """The router's JSON log lines with this message (pbdcell router), or Zenoh's raw lines (zenohd)."""
    reports = []
    for line in secured_router.log().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if entry.get("msg") == msg:
            reports.append(entry)
    return reports


def raw_lines(secured_router, text: str) -> list[str]:
    return [line for line in secured_router.log().splitlines() if text in line]


@pytest.mark.parametrize("user, password, reason", [("capture", "wrong", "wrong password"),
                                                    ("intruder", "x", "unknown user")])
def test_a_refused_login_is_logged_by_the_router(secured_router, user, password, reason):
    with pytest.raises(zenoh.ZError):
        secured_router.open(user, password).close()
    if secured_router.zenohd:
        raw = "Invalid password" if reason == "wrong password" else "Invalid user"
        assert wait_until(lambda: raw_lines(secured_router, raw))
        return
    assert wait_until(lambda: any(r["reason"] == reason for r in router_reports(secured_router, "refused login")))
    report = next(r for r in router_reports(secured_router, "refused login") if r["reason"] == reason)
    assert report["level"] == "warning" and report["peer"].startswith("127.0.0.1:")


def test_an_access_denial_is_logged_with_user_message_and_key(secured_router):
    key = f"pbd/{CELL}/planner/spoofed-by-tracker"
    with secured_router.open("tracker") as tracker:
        tracker.put(key, b"x")
        if secured_router.zenohd:
            assert wait_until(lambda: raw_lines(secured_router, f"is unauthorized to Put (ingress) on {key}"))
            return
        assert wait_until(lambda: any(r["key"] == key for r in router_reports(secured_router, "access denied")))
    (report,) = [r for r in router_reports(secured_router, "access denied") if r["key"] == key]
    assert (report["user"], report["message"], report["flow"]) == ("tracker", "put", "ingress")


def test_what_the_rules_allow_logs_no_denial_and_a_denied_subscription_is_named(secured_router):
    """Zenoh logs every kind of message it would deny on a key when it caches the key's permissions;
    a service declaring its own token and the UI probing it (its healthcheck) must not read as
    denials (they did, every healthcheck), while a subscription wider than the rules does."""
    if secured_router.zenohd:
        pytest.skip("zenohd's raw log has those lines; telling them apart is pbdcell router's")
    token, wide = f"pbd/{CELL}/health/tracker", f"pbd/{CELL}/**"
    with secured_router.open("tracker") as tracker, secured_router.open("ui") as ui:
        alive = tracker.liveliness().declare_token(token)
        assert wait_until(lambda: any(r.ok is not None for r in ui.liveliness().get(token, timeout=2.0)))
        subscriber = tracker.declare_subscriber(wide, lambda sample: None)
        assert wait_until(lambda: any(r["key"] == wide for r in router_reports(secured_router, "access denied")))
        subscriber.undeclare()
        alive.undeclare()
    denied = router_reports(secured_router, "access denied")
    assert [r for r in denied if r["key"] == token] == []
    (report,) = [r for r in denied if r["key"] == wide]
    assert (report["user"], report["message"], report["flow"]) == ("tracker", "declare_subscriber", "ingress")


def test_a_flood_of_denials_is_rate_limited(secured_router):
    if secured_router.zenohd:
        pytest.skip("zenohd logs every denial; the rate limit is pbdcell router's")
    key, marker = f"pbd/{CELL}/planner/flood", f"pbd/{CELL}/planner/flood-last"
    with secured_router.open("tracker") as tracker:
        for _ in range(200):
            tracker.put(key, b"x")
        tracker.put(marker, b"x")  # one link delivers in order: once it is logged, the flood has been read
        assert wait_until(lambda: any(r["key"] == marker for r in router_reports(secured_router, "access denied")))
    flood = [r for r in router_reports(secured_router, "access denied") if r["key"] == key]
    from pbdcell.bus.router import REPORTS_PER_MINUTE

    assert 1 <= len(flood) <= REPORTS_PER_MINUTE


def test_a_denied_command_says_so(secured_router, planner_commands_for_refusals):
    with secured_router.open("capture") as capture:
        with pytest.raises(PbdError, match="denied by the router's access control"):
            request(capture, CELL, "planner", "start_demo", timeout_s=3.0)
    with secured_router.open("ui") as ui:
        # The same command from the UI is served; one nobody serves is still "no answer".
        assert wait_until(lambda: request(ui, CELL, "planner", "status", timeout_s=3.0)["ok"])
        with pytest.raises(PbdError, match="no answer"):
            request(ui, CELL, "calibrator", "status", timeout_s=3.0)


@pytest.fixture
def planner_commands_for_refusals(secured_router):
    """A planner answering every command with a proper reply."""
    from pbdcell.bus.contract import REPLY

    with secured_router.open("planner") as session:
        def answer(query: zenoh.Query) -> None:
            query.reply(query.key_expr, REPLY.encode(REPLY.build(ok=True, error=None, result={})))

        queryable = session.declare_queryable(f"pbd/{CELL}/planner/cmd/**", answer, complete=True)
        yield
        queryable.undeclare()


def client(secured_router, user: str, password: str, *args: str) -> subprocess.CompletedProcess:
    password_file = secured_router.secrets_dir / f"test-{user}-{abs(hash(password))}.password"
    password_file.write_text(password)
    env = {"PATH": "/usr/bin:/bin", "PBD_CELL_ID": CELL, "PBD_ZENOH_CONNECT": secured_router.endpoint,
           "PBD_ZENOH_USER": user, "PBD_ZENOH_PASSWORD_FILE": str(password_file)}
    try:
        return subprocess.run([sys.executable, "-m", "pbdcell", *args], env=env, capture_output=True, text=True,
                              timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail(f"pbdcell {' '.join(args)} with a refused login never exited")


@pytest.mark.parametrize("user, password", [("capture", "wrong"), ("intruder", "x")],
                         ids=["wrong-password", "unknown-user"])
@pytest.mark.parametrize("command", [["watch", "--connect-timeout", "2"], ["health", "capture", "--timeout", "2"]],
                         ids=["watch", "health"])
def test_a_refused_login_ends_a_client_command_with_a_message(secured_router, user, password, command):
    result = client(secured_router, user, password, *command)
    assert result.returncode == 1
    assert f"refused the login of user {user!r}" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and "Timeout" not in result.stderr


def test_compose_gives_zenohd_the_log_filter_that_shows_refusals():
    import re

    from pbdcell.bus.router_log import ZENOH_LOG_FILTER
    from tests.conftest import REPO

    compose = (REPO / "compose.yaml").read_text()
    router = compose[compose.index("\n  router:"):compose.index("\n  sim:")]
    (value,) = re.findall(r'RUST_LOG: "([^"]+)"', router)
    assert value == ZENOH_LOG_FILTER

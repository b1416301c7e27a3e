"""The tracker's fixture reference on a real router: taken from the simulated Motive's static
markers, kept across a crash, taken again on command, and never lost to a damaged file."""
import json
import signal
import time

from pbdcell.bus.service import request
from tests.cell.busprobe import Collector
from tests.cell.test_mocap_pipeline import start_natnet_cell
from tests.services.liveliness import wait_alive, wait_gone


def referenced_tips(probe: Collector, since: int, timeout_s: float = 30.0) -> list[dict]:
    """Tips after the `since`-th that carry a fixture reference (at least 30 of them)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        tips = [t for t in probe.get("tip_pose")[since:] if "fixture_reference" in t]
        if len(tips) >= 30:
            return tips
        time.sleep(0.1)
    raise TimeoutError("no tip corrected to a fixture reference")


def test_the_fixture_reference_survives_a_crash_is_retaken_on_command_and_a_damaged_one_is_replaced(
        processes, bus_session, tmp_path, cell_env):
    stored = tmp_path / "fixture-reference.json"
    assert cell_env["PBD_TRACKER_FIXTURE_REFERENCE_PATH"] == str(stored)
    probe = Collector(bus_session, "test", "tip_pose")
    try:
        start_natnet_cell(processes, version="3.0", unicast=True, scenario="dwell")
        first = referenced_tips(probe, 0)[0]["fixture_reference"]
        assert json.loads(stored.read_text())["reference_id"] == first

        tracker = next(proc for name, proc, _ in processes.children if name == "tracker")
        tracker.send_signal(signal.SIGKILL)
        tracker.wait(10)
        wait_gone(bus_session, "tracker")
        since = len(probe.get("tip_pose"))
        processes.start("tracker-again", "tracker")
        wait_alive(bus_session, "tracker")
        tips = probe.wait_for("tip_pose", since + 30)[since:]
        # the stored reference, from the second tip on (the first frame's fixture is observed after its tip)
        assert {t.get("fixture_reference") for t in tips[1:]} == {first}

        reply = request(bus_session, "test", "tracker", "retake_fixture_reference", {}, operator="alice")
        assert reply["ok"] and reply["result"] == {"state": "taking_reference"}
        since = len(probe.get("tip_pose"))
        retaken = referenced_tips(probe, since)
        second = retaken[-1]["fixture_reference"]
        assert second != first and json.loads(stored.read_text())["reference_id"] == second

        processes.stop(next(proc for name, proc, _ in processes.children if name == "tracker-again"))
        wait_gone(bus_session, "tracker")
        stored.write_text('{"format": 1, "markers_mocap_mm": [[1, 2')  # a crash of some other writer, a full disk
        since = len(probe.get("tip_pose"))
        processes.start("tracker-third", "tracker")
        wait_alive(bus_session, "tracker")
        third = referenced_tips(probe, since)[-1]["fixture_reference"]
    finally:
        probe.close()
    assert third not in (first, second)
    assert json.loads(stored.read_text())["reference_id"] == third
    assert "fixture reference not usable, taking a new one" in processes.log("tracker-third")
    assert "Traceback" not in processes.log("tracker-third")

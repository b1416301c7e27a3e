"""The pointer clamped in the simulated robot's tool: `pbdcell sim --publish-truth` on a real router
follows the robot's tcp while `clamp_pointer` says the pointer is in the tool."""
import time

import numpy as np
import pytest

from pbdcell.bus.contract import ROBOT_TCP, TOPICS
from pbdcell.bus.service import Publisher, request
from pbdcell.simulation.realcell import cell_profile, cell_world
from tests.cell.busprobe import Collector
from tests.cell.test_mocap_pipeline import udp_port_pair
from tests.services.liveliness import wait_alive

FIRST_POSE_USER_MM, SECOND_POSE_USER_MM = [200.0, -300.0, 3.0], [40.0, -140.0, -57.0]
# ideal: the robot is exact; paper: its taught frame, arm, TCP and repeatability errors (a few tenths here)
ROBOT_ERROR_MM = {"ideal": (0.0, 1e-6), "paper": (0.01, 2.0)}


def first(probe: Collector, topic: str, after: int, predicate, timeout_s: float = 30.0) -> tuple[int, dict]:
    """The first message of `topic` after index `after` that satisfies `predicate`, and its index."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for index, message in enumerate(probe.get(topic)[after:], start=after):
            if predicate(message):
                return index, message
        time.sleep(0.05)
    raise TimeoutError(f"no such {topic} message")


def clamp(session, clamped) -> dict:
    return request(session, "test", "sim", "clamp_pointer", {"clamped": clamped}, timeout_s=30.0)


@pytest.mark.parametrize("profile", ["ideal", "paper"])
def test_the_simulated_motive_sees_the_pointer_in_the_robots_tool(processes, bus_session, profile):
    world = cell_world(cell_profile(profile))
    low, high = ROBOT_ERROR_MM[profile]
    port = udp_port_pair()
    processes.start("sim", "sim", "--scenario", "demo", "--unicast", "--publish-truth", "--cell-profile", profile,
                    "--command-port", str(port), "--data-port", str(port + 1))
    probe = Collector(bus_session, "test", "sim_truth", "sim_scenario")
    robot = Publisher(bus_session, TOPICS["robot_tcp"].key_for("test"), ROBOT_TCP, reliable=True)
    try:
        wait_alive(bus_session, "sim")
        probe.wait_for("sim_truth", 10, timeout_s=60)

        refused = clamp(bus_session, "yes")
        assert refused["ok"] is False and "clamped: true" in refused["error"]

        assert clamp(bus_session, True)["result"] == {"clamped": True, "pose_known": False}
        first(probe, "sim_truth", 0, lambda m: m["scenario"] == "robot_held" and m["phase"] == "out_of_view")

        for seq, pose in enumerate((FIRST_POSE_USER_MM, SECOND_POSE_USER_MM)):
            mark = probe.count("sim_truth")
            robot.send(ROBOT_TCP.build(position_mm=pose, orientation_zyz_deg=[30.0, 180.0, 180.0], seq=seq,
                                       process=False))
            expected = world.user_to_mocap(np.array(pose))
            _, truth = first(probe, "sim_truth", mark,
                             lambda m: m["phase"] == "robot_held" and np.linalg.norm(np.array(m["tip_mm"]) - expected) < 5.0)
            assert truth["scenario"] == "robot_held" and truth["seam"] is None
            assert low <= np.linalg.norm(np.array(truth["tip_mm"]) - expected) < high
        _, held = first(probe, "sim_scenario", 0, lambda m: m["scenario"] == "robot_held"
                        and m["truth"]["phases"][0]["label"] == "robot_held")
        assert held["truth"]["seams"] == {} and held["truth"]["frames"]["dropped"] == 0

        mark_truth, mark_scenario = probe.count("sim_truth"), probe.count("sim_scenario")
        assert clamp(bus_session, False)["result"] == {"clamped": False, "pose_known": True}
        _, back = first(probe, "sim_truth", mark_truth, lambda m: m["scenario"] != "robot_held")
        assert back["scenario"] in ("calibration", "s_seam", "straight_seam", "two_seams_with_transfer")
        first(probe, "sim_scenario", mark_scenario, lambda m: m["scenario"] == back["scenario"])

        # A clamp with the pose known starts at it: no frame out of view.
        mark = probe.count("sim_truth")
        assert clamp(bus_session, True)["result"] == {"clamped": True, "pose_known": True}
        _, again = first(probe, "sim_truth", mark, lambda m: m["scenario"] == "robot_held")
        assert again["phase"] == "robot_held"
        assert np.linalg.norm(np.array(again["tip_mm"]) - world.user_to_mocap(np.array(SECOND_POSE_USER_MM))) < high
        assert clamp(bus_session, False)["ok"]
    finally:
        robot.undeclare()
        probe.close()

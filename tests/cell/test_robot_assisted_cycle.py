"""The robot-assisted session, then a seam, on the simulated paper cell, every part as in production.

The simulated Motive sees the pointer clamped in the simulated robot's tool (its real arm's errors,
the bar's field, centroid bias and drift: `paper`), capture and tracker measure it over NatNet and
the bus, the calibrator fits the frame from the rests of the program the gateway runs parked over
TCP, and the seam demonstrated next is planned through the session's map and TCP error and run.
"""
import numpy as np

from pbdcell.autopilot import Autopilot
from pbdcell.bus.client import client_service
from pbdcell.bus.config import BusConfig
from pbdcell.calibration.robot_session import parked_rotation
from pbdcell.simulation.realcell import cell_profile
from pbdcell.simulation.realcell.robot import tcp_offset_mm
from tests.cell.test_teach_cycle import start_cell
from tests.services.liveliness import wait_alive


def test_a_robot_assisted_session_ties_the_seam_to_the_robot_on_the_paper_cell(processes, bus_session,
                                                                                  router_endpoint, tmp_path):
    natnet = start_cell(processes, bus_session, tmp_path, "--cell-profile", "paper")
    with client_service("autopilot", BusConfig(cell_id="test", connect=(router_endpoint,))) as svc:
        pilot = Autopilot(svc, operator="tester")
        processes.start("sim", "sim", "--scenario", "demo", "--speed", "2", "--unicast", "--publish-truth",
                        "--cell-profile", "paper", "--bind", "127.0.0.1", *natnet)
        wait_alive(bus_session, "sim")
        session = pilot.robot_session(timeout_s=300)["session"]
        result = pilot.cycle(timeout_s=200)
    print(session, result)
    assert session["poses"] == 25
    # The simulated cell's TCP error, in the tool frame, found by turning the tool at one pose.
    true_error = parked_rotation(0.0).T @ tcp_offset_mm(cell_profile("paper"))
    assert np.linalg.norm(np.subtract(session["tcp_error_tool_mm"][:2], true_error[:2])) < 0.05, session
    assert result["calibration"]["method"] == "robot_assisted" and result["calibration"]["id"] == session["id"]
    run = result["run"]
    assert run["state"] == "done"
    # Against the true seam: what one stroke per edge gives here is about 1 mm (docs/calibration.md).
    assert run["form_error"]["median_mm"] < 0.2, run["form_error"]

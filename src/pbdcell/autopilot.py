"""`pbdcell autopilot`: an operator for the simulated cell, from calibration to the weld trace.

It watches the simulated Motive's ground truth and presses the buttons an operator
would, when the virtual operator starts and ends each stroke: the X/Y edges of a
calibration, then the next seam demonstration, then plans it, loads it on the robot
gateway, declares the cell clear, arms and starts, and waits for the pen trace. Each
cycle's result compares the cell's output with the truth: the calibration's error and
the form error of the executed trace against the true seam (docs/simulation.md).
"""
from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from typing import Annotated

import numpy as np
from pydantic import Field

from pbdcell.bus.client import BusUnreachable, client_service
from pbdcell.bus.client_args import add_bus_arguments, bus_from_args
from pbdcell.bus.config import ConfigError, argument_type
from pbdcell.bus.contract import TOPICS
from pbdcell.bus.service import Service
from pbdcell.errors import PbdError
from pbdcell.form_error import path_form_error, planned_seam_paths, trace_form_error, true_seam_paths

SEAM_SCENARIOS = ("s_seam", "straight_seam")


class AutopilotError(PbdError):
    """The simulated cell did not do what a cycle needs."""


def frame_errors(frame: dict, truth_frame: dict) -> dict:
    origin = float(np.linalg.norm(np.array(frame["origin_mocap_mm"]) - truth_frame["origin_mocap_mm"]))
    measured, true = np.array(frame["R_mocap_from_user"]), np.array(truth_frame["R_mocap_from_user"])
    angle = float(np.degrees(np.arccos(np.clip(measured[:, 0] @ true[:, 0], -1.0, 1.0))))
    return {"origin_error_mm": origin, "x_axis_error_deg": angle}


class Autopilot:
    def __init__(self, svc: Service, *, operator: str = "autopilot",
                 run_robot: bool = True, transport: str | None = None) -> None:
        self.svc, self.operator = svc, operator
        self.run_robot, self.transport = run_robot, transport
        self.session: dict | None = None  # the robot-assisted session's calibration, once run
        self._events: queue.Queue = queue.Queue()
        svc.subscribe(TOPICS["sim_truth"], self._on_truth, inline=True)
        svc.subscribe(TOPICS["sim_scenario"], self._on_scenario, inline=True)

    def _on_truth(self, message: dict) -> None:
        self._events.put(("phase", message["scenario"], message["phase"]))

    def _on_scenario(self, message: dict) -> None:
        self._events.put(("scenario", message["scenario"], message["truth"]))

    def command(self, service: str, name: str, args: dict | None = None, timeout_s: float = 30.0):
        reply = self.svc.request(service, name, args, operator=self.operator, timeout_s=timeout_s)
        if not reply["ok"]:
            raise AutopilotError(f"{service} {name}: {reply['error']}")
        return reply["result"]

    def _next(self, deadline: float):
        while time.monotonic() < deadline:
            try:
                return self._events.get(timeout=0.5)
            except queue.Empty:
                continue
        raise AutopilotError("the simulated operator did not get there in time (is `pbdcell sim --publish-truth` running?)")

    def drop_queued(self) -> int:
        """Forget what the simulated operator did until now (how many events). At the end of a
        cycle: while the robot ran its seam the playlist went on, and the next cycle, replaying
        those strokes at once, would press Start and Stop within milliseconds of each other."""
        dropped = 0
        while True:
            try:
                self._events.get_nowait()
            except queue.Empty:
                return dropped
            dropped += 1

    def cycle(self, timeout_s: float = 180.0) -> dict:
        """Calibrate on the next calibration scenario, then demonstrate, plan and run the next seam."""
        deadline = time.monotonic() + timeout_s
        truths: dict[str, dict] = {}
        while True:  # a calibration scenario that starts from now on
            kind, scenario, payload = self._next(deadline)
            if kind == "scenario" and scenario == "calibration":
                truths[scenario] = payload
                break
        edge = None
        while True:
            kind, scenario, payload = self._next(deadline)
            if kind == "scenario":
                truths[scenario] = payload
                if scenario in SEAM_SCENARIOS:
                    break
                continue
            if scenario != "calibration" or self.session is not None:  # the session's frame stays in force
                continue
            if payload in ("x_line", "y_line") and edge != payload:
                edge = payload
                self.command("calibrator", "start_edge", {"edge": payload[0]})
            elif payload not in ("x_line", "y_line") and edge is not None:
                self.command("calibrator", "stop_edge")
                edge = None
        if self.session is None:
            calibration = self.command("calibrator", "compute")
            time.sleep(0.3)  # the planner hears of the new frame before recording starts
        else:
            calibration = self.session
        seam_scenario = scenario
        demo = self.command("planner", "start_demo")
        while True:
            kind, scenario, payload = self._next(deadline)
            if kind == "scenario":
                truths[scenario] = payload
                if scenario != seam_scenario:
                    break
        demo = self.command("planner", "stop_demo")
        planned = self.command("planner", "plan", {"demonstration_id": demo["id"]}, timeout_s=60.0)
        plan = self.command("planner", "get_plan", {"id": planned["plan_id"]})["plan"]
        truth = truths[seam_scenario]
        errors = frame_errors(calibration["frame"], truths["calibration"]["user_frame"])
        if "uncertainty" in calibration["frame"]:
            errors["predicted_transverse_at_1m_mm"] = calibration["frame"]["uncertainty"]["transverse_at_1m_mm"]
        result = {
            "calibration": {"id": calibration["id"], "method": calibration["frame"]["method"], **errors},
            "demonstration": {"id": demo["id"], "samples": demo["samples"], "scenario": seam_scenario},
            "plan": {"id": planned["plan_id"], "version": planned["plan_version"], "moves": planned["moves"],
                     "seams": [{k: s[k] for k in ("id", "lines", "arcs", "max_deviation_mm")} for s in plan["seams"]]},
        }
        true_paths = true_seam_paths(truth)
        planned_paths = planned_seam_paths(plan)
        if len(planned_paths) == len(true_paths) == 1:
            result["plan"]["form_error"] = path_form_error(next(iter(planned_paths.values())),
                                                           next(iter(true_paths.values())))
        if self.run_robot:
            result["run"] = self._run(planned["plan_id"], list(true_paths.values()), deadline)
        self.drop_queued()
        return result

    def robot_session(self, timeout_s: float = 600.0) -> dict:
        """The robot-assisted session, as an operator runs it: clamp the pointer in the tool (the
        simulated Motive's `clamp_pointer`), run the calibrator's parked-pose program on the robot,
        compute the frame from it, unclamp. Its frame then stays in force for the cycles."""
        deadline = time.monotonic() + timeout_s
        self.command("sim", "clamp_pointer", {"clamped": True})
        try:
            session = self.command("calibrator", "robot_session_plan")
            run = self._run(session["plan_id"], [], deadline, park_s=session["park_s"])
            if run["state"] != "done":
                raise AutopilotError(f"the session's program ended {run['state']}: {run['reason']}")
            calibration = self.command("calibrator", "compute_robot_session")
        finally:
            self.command("sim", "clamp_pointer", {"clamped": False})
        time.sleep(0.3)  # the planner hears of the new frame before recording starts
        self.session = calibration
        self.drop_queued()  # the playlist was paused; what came before the session is stale
        return {"session": {"id": calibration["id"], "session_id": session["session_id"], "poses": calibration["poses"],
                            "rms_mm": calibration["rms_mm"], "tcp_error_tool_mm": calibration["tcp_error_tool_mm"],
                            "held_out_median_mm": calibration["held_out_median_mm"],
                            "held_out_max_mm": calibration["held_out_max_mm"], "run_id": run["run_id"]}}

    def _run(self, plan_id: str, true_paths: list, deadline: float, park_s: float | None = None) -> dict:
        args = {"plan_id": plan_id} if self.transport is None else {"plan_id": plan_id, "transport": self.transport}
        if park_s is not None:
            args["park_s"] = park_s
        loaded = self.command("robot-gateway", "load_plan", args)
        self.command("robot-gateway", "declare_clear", {"clear": True})
        self.command("robot-gateway", "arm")
        self.command("robot-gateway", "start")
        while time.monotonic() < deadline:
            state = self.command("robot-gateway", "status")
            if state["state"] in ("done", "halted", "error"):
                break
            time.sleep(0.2)
        else:
            raise AutopilotError("the robot did not finish in time")
        run = {"run_id": loaded["run_id"], "state": state["state"], "executed": state["executed"],
               "count": state["count"], "reason": state["reason"]}
        if state["state"] == "done":
            # The simulated controller publishes the run's trace before it reports "done".
            trace = self.svc.latched(TOPICS["pen_trace"])
            if trace and trace["points_mm"]:
                run["pen_trace_points"] = len(trace["points_mm"])
                run["form_error"] = trace_form_error(trace["points_mm"], true_paths)
        return run


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell autopilot", description=__doc__)
    parser.add_argument("--cycles", type=argument_type(Annotated[int, Field(ge=1, le=1_000_000)], "count"), default=1)
    parser.add_argument("--no-robot", action="store_true", help="stop after planning")
    parser.add_argument("--transport", choices=["socket", "ftp"], help="default: the gateway's own")
    parser.add_argument("--robot-assisted", action="store_true",
                        help="first run the robot-assisted session (the pointer clamped in the tool, the robot "
                             "parked at known poses) and plan every cycle's seam in its frame")
    parser.add_argument("--timeout", type=argument_type(Annotated[float, Field(gt=0, le=86_400, allow_inf_nan=False)],
                                                        "seconds"), default=300.0, help="seconds per cycle")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    try:
        bus = bus_from_args(args)
    except ConfigError as error:
        print(f"pbdcell autopilot: {error}", file=sys.stderr)
        return 2
    try:
        svc = client_service("autopilot", bus, 10.0)
    except BusUnreachable as error:
        print(f"pbdcell autopilot: {error}", file=sys.stderr)
        return 1
    with svc:
        pilot = Autopilot(svc, run_robot=not args.no_robot, transport=args.transport)
        try:
            if args.robot_assisted:
                print(json.dumps(pilot.robot_session()), flush=True)
            for _ in range(args.cycles):
                print(json.dumps(pilot.cycle(args.timeout)), flush=True)
        except (PbdError, KeyboardInterrupt) as error:
            print(f"pbdcell autopilot: {error}", file=sys.stderr)
            return 1
    return 0

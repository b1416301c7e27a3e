"""The simulated controller on the bus: its tool position per move and the pen trace of each run."""
from __future__ import annotations

import threading

import numpy as np

from pbdcell.bus.contract import ARC_STATE, PEN_TRACE, ROBOT_TCP, TOPICS, WELD_MADE

PATH_POINTS_MAX = 4000  # the whole tool path is decimated to this for the UI; the pen trace is not
BEAD_POINTS_MAX = 2000  # each bead's arc-on trace is decimated to this on the bus (the --weld-out file has all)


class SimRobotBus:
    """Listens to a SimController's events and publishes `robot_tcp` and, at each run's end, `pen_trace`."""

    def __init__(self, svc, controller, dt_s: float = 0.01) -> None:
        self.controller, self.dt_s = controller, dt_s
        self.tcp = svc.publisher(TOPICS["robot_tcp"], reliable=False)
        self.pen = svc.publisher(TOPICS["pen_trace"], latched=True)
        self.arc = svc.publisher(TOPICS["arc_state"], latched=True)
        self.weld = svc.publisher(TOPICS["weld_made"], latched=True)
        self._run_start = 0
        self._weld_start = (0, 0, 0, 0)
        self._executed = 0
        self._lock = threading.Lock()
        controller.add_listener(self.on_event)

    def on_event(self, message: dict) -> None:
        event = message.get("event")
        if event == "arc":
            self.arc.send(ARC_STATE.build(state=message["state"], gas_on=bool(message["gas_on"]),
                                          seam=int(message["seam"]), t_s=float(message["t_s"]),
                                          position_mm=message["position_mm"]))
        elif event == "program_loaded":
            if message.get("resume_after"):
                return  # the same run, resumed after a dropped link or a restart: its trace goes on
            report = self.controller.weld_report()
            with self._lock:
                self._run_start, self._executed = len(self.controller.trace(self.dt_s)["t_s"]), 0
                self._weld_start = tuple(len(report[key]) for key in ("beads", "ignitions", "events", "stops"))
        elif event == "executed":
            status, move = self.controller.status(), self.controller.last_move() or {}
            with self._lock:  # by seq, not by event: a run resumed after a dropped link reports on from its last
                self._executed = max(self._executed, int(message["seq"]))
            self.tcp.send(ROBOT_TCP.build(position_mm=[float(v) for v in status["position_mm"]],
                                          orientation_zyz_deg=status["orientation_zyz_deg"], seq=int(message["seq"]),
                                          process=bool(move.get("process", False))))
        elif event in ("done", "halted", "error"):
            # The program's end can come before the last moves' progress reports (they are written by
            # its condition handlers): "done" says how many moves ran, "halted" the last one.
            reached = message.get("count") if event == "done" else message.get("last_executed")
            if isinstance(reached, int):
                with self._lock:
                    self._executed = max(self._executed, reached)
            self.publish_weld()
            self.publish_trace()

    def publish_weld(self) -> None:
        report = self.controller.weld_report()
        with self._lock:
            starts = self._weld_start
        parts = {key: report[key][start:] for key, start in zip(("beads", "ignitions", "events", "stops"), starts)}
        for bead in parts["beads"]:
            points = bead["points_mm"]
            step = max(1, int(np.ceil(len(points) / BEAD_POINTS_MAX)))
            bead["points_mm"] = points[::step] + ([points[-1]] if points and (len(points) - 1) % step else [])
        self.weld.send(WELD_MADE.build(**parts))

    def publish_trace(self) -> None:
        trace = self.controller.trace(self.dt_s)
        with self._lock:
            start, executed = self._run_start, self._executed
        points, process = trace["p_mm"][start:], trace["process"][start:]
        step = max(1, int(np.ceil(len(points) / PATH_POINTS_MAX)))
        self.pen.send(PEN_TRACE.build(points_mm=points[process].tolist(), moves=executed,
                                      path_mm=points[::step].tolist()))

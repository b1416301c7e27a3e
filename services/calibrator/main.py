"""calibrator: guided X-line / Y-line acquisition from the tip stream, fit, store, publish.

Commands (pbd/<cell>/calibrator/cmd/...): start_edge {edge: x|y, purpose: calibrate|verify,
add_stroke: bool (trace the edge once more into the same buffer: the strokes are pooled)},
stop_edge, compute {method?}, calibrate_traces {x_line, y_line} (traces given directly),
verify {edge}, history, get {id}, make_current {id}, status; the robot-assisted session (session.py):
robot_session_plan (a new session: its parked-pose program, which the robot gateway fetches with
get_session_plan {id} and runs with load_plan {plan_id, park_s}), compute_robot_session (after the
run: the frame from the parked poses, method robot_assisted). Every calibration is stored
(SQLite) before it is acknowledged; the frame in force is published latched on
`user_frame` at start and whenever it changes.
"""
from __future__ import annotations

import threading
import time
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, Field

from pbdcell.bus.config import Counts3, ServiceSettings, Text, Vector3
from pbdcell.bus.contract import ACQUISITION, TOPICS, USER_FRAME
from pbdcell.bus.service import running
from pbdcell.bus.startup import open_state, service_main, service_settings
from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.contact import fit_user_frame_seated
from pbdcell.calibration.edges import pooled_strokes
from pbdcell.calibration.errors import CalibrationError
from pbdcell.calibration.robot_session import DEFAULT_BOX_MAX_USER_MM, DEFAULT_BOX_MIN_USER_MM, GRID, check_grid
from pbdcell.calibration.verify import verify_edge
from pbdcell.errors import PbdError
from pbdcell.storage.calibrations import Calibration, CalibrationStore
from pbdcell.storage.robot_sessions import SessionStore

from .session import RobotSessions

BUFFERS = ("x", "y", "verify_x", "verify_y")


def _session_grid(value: tuple[int, int, int]) -> tuple[int, int, int]:
    try:
        return check_grid(value)
    except CalibrationError as error:
        raise ValueError(str(error)) from None


class CalibratorSettings(ServiceSettings):
    db_path: Text = Field("var/calibrator.sqlite", description="calibration store (SQLite)")
    tip_radius_mm: Annotated[float, Field(ge=0, le=50, allow_inf_nan=False)] = Field(
        3.0, description="the pointer's tip ball radius, mm")
    cuboid_height_mm: Annotated[float, Field(gt=0, le=2000, allow_inf_nan=False)] = Field(
        80.0, description="height of the calibration block, mm (the simulated cell's is 80)")
    method: Literal["optimal", "paper", "seated"] = Field(
        "optimal", description="fitting method: optimal or paper (calibration.fit.METHODS), or seated: the optimal "
                               "fit on the points where the ball sat in the corner (calibration.contact)")
    max_points: Annotated[int, Field(ge=10, le=10_000_000)] = Field(
        120_000, description="tip samples kept per buffer (1000 s at 120 Hz)")
    session_box_min_user_mm: Vector3 = Field(
        DEFAULT_BOX_MIN_USER_MM, description="the robot-assisted session's poses fill this box, its min corner "
                                             "(x,y,z user mm; around the work the seams are on)")
    session_box_max_user_mm: Vector3 = Field(DEFAULT_BOX_MAX_USER_MM, description="the box's max corner")
    session_grid: Annotated[Counts3, AfterValidator(_session_grid)] = Field(
        GRID, description="the session's poses along user x, y, z (x,y,z; at least 2 each, 20 to 100 in all: "
                          "more poses, a better map, more robot time)")


class Acquisitions:
    """Tip samples collected into one buffer at a time, while the operator traces an edge; a buffer
    holds one stroke, or several when the edge is traced again with add_stroke."""

    def __init__(self, max_points: int) -> None:
        self.max_points = max_points
        self.buffers: dict[str, list[list[list[float]]]] = {name: [] for name in BUFFERS}  # strokes of samples
        self.references: dict[str, set] = {name: set() for name in BUFFERS}  # the tips' fixture references
        self.active: str | None = None
        self.last_tip: list[float] | None = None
        self._lock = threading.Lock()

    def start(self, edge: str, purpose: str, add_stroke: bool = False) -> str:
        if edge not in ("x", "y") or purpose not in ("calibrate", "verify"):
            raise PbdError("start_edge needs edge x or y and purpose calibrate or verify")
        name = edge if purpose == "calibrate" else f"verify_{edge}"
        with self._lock:
            strokes = self.buffers[name] if add_stroke and purpose == "calibrate" else []
            if not strokes:
                self.references[name] = set()
            strokes.append([])
            self.buffers[name] = strokes
            self.active = name
        return name

    def _points(self, name: str) -> int:
        return sum(len(stroke) for stroke in self.buffers[name])

    def _strokes(self, name: str) -> int:
        return sum(1 for stroke in self.buffers[name] if stroke)  # a stroke stopped before any tip is none

    def stop(self) -> dict:
        with self._lock:
            name, self.active = self.active, None
            return {"buffer": name, "points": self._points(name) if name else 0,
                    "strokes": self._strokes(name) if name else 0}

    def add(self, tip: dict) -> None:
        t = tip["mocap_timestamp_s"]
        sample = [tip["receive_time_ns"] / 1e9 if t is None else t, *tip["tip_mm"]]
        with self._lock:
            self.last_tip = tip["tip_mm"]
            if self.active and self._points(self.active) < self.max_points:
                self.buffers[self.active][-1].append(sample)
                self.references[self.active].add(tip.get("fixture_reference"))

    def fixture_reference(self, *names: str) -> str | None:
        """The one fixture reference the buffers' tips were corrected to (None: uncorrected tips).
        Uncorrected tips beside corrected ones are the same view: the tracker took its reference
        from those frames (its first second)."""
        with self._lock:
            seen = set().union(*(self.references[name] for name in names)) - {None}
        if len(seen) > 1:
            raise PbdError("the tracker's fixture reference changed while the edges were traced ("
                           + ", ".join(sorted(str(r) for r in seen)) + "): trace them again")
        return next(iter(seen), None)

    def strokes(self, name: str) -> list[np.ndarray]:
        """The buffer's strokes that hold samples, each (N, 4): t, x, y, z."""
        with self._lock:
            return [np.array(stroke, dtype=float).reshape(-1, 4) for stroke in self.buffers[name] if stroke]

    def trace(self, name: str) -> np.ndarray:
        strokes = self.strokes(name)
        return np.vstack(strokes) if strokes else np.zeros((0, 4))

    def feedback(self, robot_session: dict | None = None) -> dict:
        """The acquisition message; `robot_session`: the session's status beside it (RobotSessions.status)."""
        with self._lock:
            active = self.active
            samples = [s for stroke in self.buffers[active] for s in stroke] if active else []
            points = np.array(samples, dtype=float)[:, 1:] if samples else None
            span = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) if points is not None else 0.0
            return ACQUISITION.build(
                edge=active[-1] if active else None,
                purpose=None if active is None else ("verify" if active.startswith("verify") else "calibrate"),
                active=active is not None, points={k: self._points(k) for k in self.buffers},
                strokes={k: self._strokes(k) for k in self.buffers},
                span_mm=span, last_tip_mm=self.last_tip,
                **({} if robot_session is None else {"robot_session": robot_session}))


def frame_message(calibration: Calibration, since_ns: int) -> dict:
    frame = calibration.frame
    return USER_FRAME.build(calibration_id=calibration.id, origin_mocap_mm=frame["origin_mocap_mm"],
                            R_mocap_from_user=frame["R_mocap_from_user"], frame=frame, since_ns=since_ns)


class Calibrator:
    def __init__(self, settings: CalibratorSettings, store: CalibrationStore, publish_frame,
                 warn=lambda text: None) -> None:
        self.settings, self.store, self.publish_frame = settings, store, publish_frame
        self.acquisitions = Acquisitions(settings.max_points)
        self.sessions = RobotSessions(SessionStore(store.db), warn)

    def on_tip(self, tip: dict) -> None:
        self.acquisitions.add(tip)
        self.sessions.on_tip(tip)

    def fit(self, x_strokes: list[np.ndarray], y_strokes: list[np.ndarray], method: str):
        """One stroke per edge as it came (the fit trims its rests); several pooled, each trimmed first."""
        options = dict(tip_radius=self.settings.tip_radius_mm, cuboid_height=self.settings.cuboid_height_mm)
        if method == "seated":
            fit = fit_user_frame_seated
        elif method in ("optimal", "paper"):
            fit, options["method"] = fit_user_frame, method
        else:
            raise PbdError(f"method must be optimal, paper or seated, not {method!r}")
        if len(x_strokes) == 1 and len(y_strokes) == 1:
            return fit(x_strokes[0][:, 1:], y_strokes[0][:, 1:], **options)
        x = pooled_strokes([s[:, 1:] for s in x_strokes], "X line")
        y = pooled_strokes([s[:, 1:] for s in y_strokes], "Y line")
        return fit(x, y, trim_rest=False, **options)

    def calibrate(self, x_strokes: list[np.ndarray], y_strokes: list[np.ndarray], operator: str | None,
                  method: str | None, fixture_reference: str | None = None) -> dict:
        # an edge never traced is one empty stroke: the fit says how many points it needs
        x_strokes, y_strokes = (strokes or [np.zeros((0, 4))] for strokes in (x_strokes, y_strokes))
        result = self.fit(x_strokes, y_strokes, method or self.settings.method)
        x_line, y_line = np.vstack(x_strokes), np.vstack(y_strokes)
        # the view of the bar the frame is in: a demonstration in another one is refused (the planner)
        frame = {**result.to_json(), "fixture_reference": fixture_reference}
        calibration = self.store.add(frame, x_line, y_line, operator)
        self.publish_frame(frame_message(calibration, time.time_ns()))
        return {"id": calibration.id, "frame": calibration.frame}

    # command handlers: (args, operator) -> result
    def start_edge(self, args: dict, operator: str | None) -> dict:
        return {"buffer": self.acquisitions.start(args.get("edge", ""), args.get("purpose", "calibrate"),
                                                  add_stroke=bool(args.get("add_stroke", False)))}

    def stop_edge(self, args: dict, operator: str | None) -> dict:
        return self.acquisitions.stop()

    def compute(self, args: dict, operator: str | None) -> dict:
        return self.calibrate(self.acquisitions.strokes("x"), self.acquisitions.strokes("y"), operator,
                              args.get("method"), self.acquisitions.fixture_reference("x", "y"))

    def calibrate_traces(self, args: dict, operator: str | None) -> dict:
        try:
            x_line, y_line = (np.array(args[k], dtype=float).reshape(-1, 4) for k in ("x_line", "y_line"))
        except (KeyError, ValueError, TypeError):
            raise PbdError("calibrate_traces needs x_line and y_line as lists of [t, x, y, z]") from None
        return self.calibrate([x_line], [y_line], operator, args.get("method"))

    def verify(self, args: dict, operator: str | None) -> dict:
        """The deviation of a re-traced edge (the verify buffer, or `trace` [[t, x, y, z]...]) from the current frame."""
        edge = args.get("edge", "x")
        if edge not in ("x", "y"):
            raise PbdError("verify needs edge x or y")
        current = self.store.current()
        if current is None:
            raise PbdError("no current calibration to verify")
        if "trace" in args:
            try:
                trace = np.array(args["trace"], dtype=float).reshape(-1, 4)
            except (ValueError, TypeError):
                raise PbdError("trace must be a list of [t, x, y, z]") from None
        else:
            trace = self.acquisitions.trace(f"verify_{edge}")
        return {"calibration_id": current.id, **verify_edge(trace[:, 1:], current.frame, edge)}

    def history(self, args: dict, operator: str | None) -> list:
        return self.store.history()

    def get(self, args: dict, operator: str | None) -> dict:
        calibration = self.store.get(str(args.get("id")))
        return {**calibration.summary(), "frame": calibration.frame,
                "x_line": calibration.x_line.tolist(), "y_line": calibration.y_line.tolist()}

    def make_current(self, args: dict, operator: str | None) -> dict:
        calibration = self.store.make_current(str(args.get("id")))
        self.publish_frame(frame_message(calibration, time.time_ns()))
        return calibration.summary()

    # -- the robot-assisted session (session.py)
    def robot_session_plan(self, args: dict, operator: str | None) -> dict:
        """{box_min_user_mm, box_max_user_mm, grid}: the box the poses fill (both or neither; the settings'
        box when neither is given) and how many along user x, y, z (the settings' grid when not given)."""
        given = [key for key in ("box_min_user_mm", "box_max_user_mm") if args.get(key) is not None]
        if len(given) == 1:
            raise PbdError("robot_session_plan takes both box corners (box_min_user_mm and box_max_user_mm) or neither")
        low, high = ((args["box_min_user_mm"], args["box_max_user_mm"]) if given else
                     (self.settings.session_box_min_user_mm, self.settings.session_box_max_user_mm))
        grid = self.settings.session_grid if args.get("grid") is None else args["grid"]
        current = self.store.current()
        frame = None if current is None else {"calibration_id": current.id, **{
            key: current.frame[key] for key in ("origin_mocap_mm", "R_mocap_from_user")}}
        return self.sessions.new(frame, low, high, grid)

    def get_session_plan(self, args: dict, operator: str | None) -> dict:
        return self.sessions.plan(str(args.get("id")))

    def compute_robot_session(self, args: dict, operator: str | None) -> dict:
        frame = self.sessions.frame(self.settings.tip_radius_mm, self.settings.cuboid_height_mm)
        empty = np.zeros((0, 4))
        calibration = self.store.add(frame, empty, empty, operator)
        self.publish_frame(frame_message(calibration, time.time_ns()))
        session = frame["robot_session"]
        return {"id": calibration.id, "frame": calibration.frame, "rms_mm": session["rms_mm"],
                "tcp_error_tool_mm": session["tcp_error_tool_mm"], "poses": session["poses"],
                "held_out_median_mm": session["held_out_median_mm"], "held_out_max_mm": session["held_out_max_mm"],
                "tcp_check_rms_mm": session["tcp_check_rms_mm"], "unmeasured_moves": session["unmeasured_moves"]}

    def status(self, args: dict, operator: str | None) -> dict:
        # The block's geometry too: the UI draws the cuboid and the edges to trace from it.
        return {"current": self.store.current_id(), "tip_radius_mm": self.settings.tip_radius_mm,
                "cuboid_height_mm": self.settings.cuboid_height_mm, **self.acquisitions.feedback(),
                "robot_session": self.sessions.status()}


@service_main("calibrator")
def main(argv: list[str]) -> int:
    settings, bus, _ = service_settings("calibrator", CalibratorSettings, argv, description=__doc__)
    store = open_state(CalibrationStore, settings.db_path)
    with running("calibrator", bus) as svc:
        frames = svc.publisher(TOPICS["user_frame"], latched=True)
        feedback = svc.publisher(TOPICS["calibration_acquisition"], reliable=False)
        calibrator = Calibrator(settings, store, frames.send, svc.log.warning)
        if calibrator.sessions.session_id is not None:
            svc.log.info("robot session read back", session_id=calibrator.sessions.session_id,
                         states=len(calibrator.sessions.states), tips=len(calibrator.sessions.tips))
        current = store.current()
        if current is not None:
            frames.send(frame_message(current, time.time_ns()))
            svc.log.info("current calibration", id=current.id)
        for name in ("start_edge", "stop_edge", "compute", "calibrate_traces", "verify", "history", "get",
                     "make_current", "status", "robot_session_plan", "get_session_plan", "compute_robot_session"):
            svc.command(name, getattr(calibrator, name))
        svc.subscribe(TOPICS["tip_pose"], calibrator.on_tip)
        svc.subscribe(TOPICS["robot_state"], calibrator.sessions.on_robot_state)
        svc.every(0.5, lambda: feedback.send(calibrator.acquisitions.feedback(calibrator.sessions.status())))
        svc.every(0.5, calibrator.sessions.flush)
        svc.wait()
        calibrator.sessions.flush()     # a stop's last tips too
    store.db.close()
    return 0

"""robot-gateway: check a stored plan, send it to the robot controller, run it safely.

The controller brand is the robot backend of `robot_backend` (pbdcell.robot.backend,
docs/robot-backends.md; Comau PDL2 is the first): the gateway asks it for the arm model the
safety check uses, the plan in the controller's form and the link that runs it.

Commands (pbd/<cell>/robot-gateway/cmd/...): load_plan {plan_id, version?, transport?, dry_run?,
speed_percent?, step_mode?, park_s?}, check_plan {plan_id, version?}, declare_clear {clear}, arm, disarm,
start, stop, step, set_override {percent}, acknowledge {id}, alarms, status, runs, run_events {id},
pen_trace {id?}. The plan is fetched from the planner, checked against
the workspace, the arm's reach (the NS-16's for Comau) and the speed limits (refused with the move and the
reason), and logged durably with every event of its run. Motion starts only while the
cell is declared clear and the run is armed; stop, leaving the cell or a lost link halts
it, and every run needs declaring clear and arming again (the clearance ends with the run).
Single step releases one move per `step` (socket transport: the resident program's move gate);
`set_override` changes the speed override live; `park_s` is single step released by the gateway itself,
the arm resting park_s seconds at the end of each move (a robot-assisted session measures the tool there). Alarms and events go to a durable, bounded log
(storage.alarms) published on robot-gateway/alarms; operators acknowledge alarms one by one.

Everything that outlives a process is in the run log (`db_path`): the runs, their events, the
pen trace the simulated controller publishes at each run's end, and the clearance with the run
it was declared for. A restarted gateway resumes from it: the last run's state, a loaded run
still loaded (and still clear if it was), a run that was moving marked as an error. Arming is
never resumed: it is the last deliberate act before motion, so a restart asks for it again.
"""
from __future__ import annotations

import threading
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from pbdcell.bus.config import Port, Pose6, PositiveFloat, ServiceSettings, Text, Vector3
from pbdcell.bus.contract import ROBOT_ALARMS, ROBOT_STATE, TOPICS
from pbdcell.bus.service import Service, running
from pbdcell.bus.startup import open_state, service_main, service_settings
from pbdcell.calibration.robot_session import SESSION_PREFIX
from pbdcell.errors import PbdError
from pbdcell.robot import safety
from pbdcell.robot.backend import DEFAULT_BACKEND, BackendName, Controller, ControllerLink, Encoding, backend_named
from pbdcell.robot.interlock import Interlock
from pbdcell.planning.plan_schema_v3 import upgrade_plan
from pbdcell.robot.run_options import with_run_options
from pbdcell.storage.alarms import AlarmLog
from pbdcell.storage.runs import RunLog
from pbdcell.welding.wiring import load_wiring

FINAL_STATES = ("done", "halted", "error")


class GatewaySettings(ServiceSettings):
    robot_backend: BackendName = Field(DEFAULT_BACKEND, description="the controller brand and language "
                                                                    "(docs/robot-backends.md)")
    transport: Literal["socket", "ftp"] = Field("socket", description="how plans reach the controller")
    controller_host: Text = Field("127.0.0.1", description="the robot controller's address")
    tcp_port: Port = Field(5151, description="the resident program's socket port")
    ftp_port: Port = Field(2121, description="the controller's FTP port")
    ftp_user: Text = Field("pbd", description="FTP user")
    ftp_password: str = Field("pbd", description="FTP password (environment or file only)",
                              json_schema_extra={"flag": False})
    ftp_password_file: Text = Field("", description="a mounted secret holding the FTP password (wins over ftp_password)")
    plan_name: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,19}$")] = Field(
        "pbdplan", description="the file name on the controller's UD: (FTP mode)")
    db_path: Text = Field("var/gateway.sqlite", description="the run log and the alarm log (SQLite)")
    alarm_log_size: Annotated[int, Field(ge=10, le=100000)] = Field(
        500, description="entries the alarm and event log keeps (the oldest events and acknowledged alarms go first)")
    # The workspace and speed limits: safety.py holds the one definition these default to.
    workspace_min_mm: Vector3 = Field(safety.WORKSPACE_MIN_MM, description="workspace box low corner, user frame, mm")
    workspace_max_mm: Vector3 = Field(safety.WORKSPACE_MAX_MM, description="workspace box high corner, user frame, mm")
    max_speed_mm_s: PositiveFloat = Field(safety.MAX_SPEED_MM_S, description="travel speed limit, mm/s")
    max_process_speed_mm_s: PositiveFloat = Field(safety.MAX_PROCESS_SPEED_MM_S,
                                                  description="welding speed limit, mm/s")
    user_frame_in_base: Pose6 = Field(safety.USER_FRAME_IN_BASE,
                                      description="the user frame in the robot base, POS x,y,z (mm),a,e,r (deg)")
    seam_records: bool = Field(True, description="send plans with welding data (format 2, or 3 with schedules) as record version 2 (the cell's wiring and each "
                                                 "seam's schedule; the controller runs the arc sequence); off: version 1 "
                                                 "records (torch on / off) for every plan")
    weld_wiring_file: Text = Field("", description="the cell's welding I/O wiring and arc-start settings (JSON, "
                                                   "docs/welding.md); empty: the shipped default")

    @model_validator(mode="after")
    def _limits_hold(self):
        self.limits()  # a box with min above max is refused here, with the reason
        if self.transport not in self.backend().transports:
            raise ValueError(f"transport {self.transport} is not one of the {self.robot_backend} backend's: "
                             f"{', '.join(self.backend().transports)}")
        try:
            load_wiring(self.weld_wiring_file)   # a bad wiring file is refused at start, by field
        except PbdError as error:
            raise ValueError(str(error)) from None
        return self

    def limits(self) -> safety.Limits:
        try:
            return self._limits()
        except safety.SafetyError as error:
            raise ValueError(str(error)) from None

    def _limits(self) -> safety.Limits:
        return safety.Limits(workspace_min_mm=tuple(self.workspace_min_mm), workspace_max_mm=tuple(self.workspace_max_mm),
                             max_speed_mm_s=self.max_speed_mm_s, max_process_speed_mm_s=self.max_process_speed_mm_s,
                             user_frame_in_base=tuple(self.user_frame_in_base))

    def backend(self):
        return backend_named(self.robot_backend)

    def controller(self) -> Controller:
        return Controller(host=self.controller_host, tcp_port=self.tcp_port, ftp_port=self.ftp_port,
                          ftp_user=self.ftp_user, password=self.password(), plan_name=self.plan_name)

    def password(self) -> str:
        if not self.ftp_password_file:
            return self.ftp_password
        try:
            return Path(self.ftp_password_file).read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as error:
            raise PbdError(f"ftp_password_file {self.ftp_password_file}: cannot read it: "
                           f"{getattr(error, 'strerror', None) or error}") from None


INTERRUPTED = "the gateway restarted during the run; the controller halts without its link"


def resumed_state(run: dict | None, clearance: tuple[str | None, bool]) -> tuple[dict, bool, dict | None]:
    """The gateway's state fields, the cell's clearance and an event to log, from the run log.

    `run` is RunLog.latest_run(), `clearance` RunLog.clearance(). The clearance holds only for the
    run it was declared for, and only while that run has not moved: a finished or interrupted run
    ended it (it is per run).
    """
    saved_run, clear = clearance
    if run is None:
        return {}, clear and saved_run is None, None
    count = len(run["plan"].get("moves", ()))
    fields = {"plan_id": run["plan_id"], "plan_version": run["plan_version"], "run_id": run["id"],
              "transport": run["transport"], "executed": 0, "count": count, "reason": None}
    moves = run["plan"].get("moves", ())
    fields["arc_restarts"] = [{"seq": e["seq"], "restarts": e.get("restarts", 0),
                               "seam": moves[e["seq"] - 1].get("seam") if 1 <= e["seq"] <= len(moves) else None}
                              for e in run["events"] if e.get("state") == "arc_restart" and isinstance(e.get("seq"), int)]
    states = [e.get("state") for e in run["events"]]
    last_final = max((i for i, s in enumerate(states) if s in FINAL_STATES), default=-1)
    last_start = max((i for i, s in enumerate(states) if s == "start"), default=-1)
    if last_start > last_final:
        fields.update(state="error", reason=INTERRUPTED)
        return fields, False, {"state": "error", "reason": INTERRUPTED}
    if last_final >= 0:
        final = run["events"][last_final]
        fields.update(state=states[last_final], reason=final.get("reason"),
                      executed=count if states[last_final] == "done" else 0)
        return fields, False, None
    fields["state"] = "loaded"
    return fields, clear and saved_run == run["id"], None


class Gateway:
    def __init__(self, svc: Service, settings: GatewaySettings, log: RunLog, publish, publish_alarms=None) -> None:
        self.svc, self.settings, self.runlog, self.publish = svc, settings, log, publish
        self.alarms = AlarmLog(log.db, settings.alarm_log_size)
        self.publish_alarms = publish_alarms or (lambda message: None)
        self._client: ControllerLink | None = None
        self.backend = settings.backend()
        self.limits = settings.limits()
        self.interlock = Interlock()
        self._lock = threading.Lock()
        self._plan: dict | None = None
        self._records: list | None = None
        self._runner: threading.Thread | None = None
        self.state = {"state": "idle", "transport": settings.transport, "connected": False, "plan_id": None,
                      "plan_version": None, "run_id": None, "executed": 0, "count": 0, "reason": None,
                      "step_mode": False, "step_waiting": None, "dry_run": False, "override_percent": 100,
                      "park_s": None}
        self._resume()

    def _resume(self) -> None:
        run = self.runlog.latest_run()
        fields, clear, event = resumed_state(run, self.runlog.clearance())
        self.state.update(fields)
        if event is not None:
            self.runlog.event(run["id"], event)
        if run is not None and fields["state"] in ("loaded", "halted"):
            # The plan as it was checked and sent (run options applied): it can be armed and started again.
            # A run logged before plan format 3 holds its plan as it was: upgraded here (it was checked then).
            self._plan = upgrade_plan(run["plan"])
            self._records = self._records_for(self._plan)
        self._set_clear(clear)

    def _arc_sequence(self, plan: dict) -> bool:
        """Whether the (format 3) plan goes as version 2 records (the arc sequence: it has welding
        data) or version 1 (torch on / off)."""
        return self.settings.seam_records and "schedules" in plan

    def _records_for(self, plan: dict):
        """The format 3 plan in the controller's form (the backend's encoding). Plans without
        welding data (a pen, or a format 1 plan from before welding) run torch on / off; plans
        with it get the arc sequence, with the cell's wiring (weld_wiring_file)."""
        arc_sequence = self._arc_sequence(plan)
        wiring = load_wiring(self.settings.weld_wiring_file) if arc_sequence else None
        return self.backend.encode_plan(plan, Encoding(user_frame_in_base=tuple(self.settings.user_frame_in_base),
                                                       arc_sequence=arc_sequence, wiring=wiring))

    def _set_clear(self, clear: bool) -> None:
        """The interlock's clearance, saved with the run it is for (it survives a restart, per run)."""
        self.interlock.declare_cell_clear(clear)
        self.runlog.save_clearance(self.state["run_id"], clear)

    # -- state on the bus
    def snapshot(self) -> dict:
        with self._lock:
            state = dict(self.state)
        return ROBOT_STATE.build(**state, cell_clear=self.interlock.cell_clear, armed=self.interlock.armed,
                                 open_alarms=self.alarms.open_count())

    def alarm_snapshot(self) -> dict:
        return ROBOT_ALARMS.build(entries=self.alarms.recent(), open_alarms=self.alarms.open_count(),
                                  size=self.alarms.size(), limit=self.alarms.limit)

    def note(self, severity: str, kind: str, message: str, operator: str | None = None) -> None:
        """One entry in the alarm and event log, published with the state (its open alarm count)."""
        self.alarms.add(severity, kind, message, self.state.get("run_id"), operator)
        self.publish_alarms(self.alarm_snapshot())
        self.publish(self.snapshot())

    def _update(self, **fields) -> None:
        with self._lock:
            self.state.update(fields)
        self.publish(self.snapshot())

    # -- commands
    def _fetch(self, args: dict) -> tuple[str, int, dict]:
        plan_id = args.get("plan_id")
        if not plan_id:
            raise PbdError("needs plan_id")
        # A robot-assisted session's parked-pose program is the calibrator's, every other plan the planner's.
        source, command = (("calibrator", "get_session_plan") if str(plan_id).startswith(SESSION_PREFIX)
                           else ("planner", "get_plan"))
        reply = self.svc.request(source, command, {"id": plan_id, "version": args.get("version")})
        if not reply["ok"]:
            raise PbdError(f"the {source} cannot give {plan_id}: {reply['error']}")
        stored = reply["result"]
        return stored["plan_id"], stored["plan_version"], stored["plan"]

    def check_plan(self, args: dict, operator: str | None) -> dict:
        _, _, plan = self._fetch(args)
        return {"refusals": [{"move": r.move_index, "rule": r.rule, "reason": r.reason}
                             for r in safety.check_plan(plan, self.limits, self.backend)]}

    def load_plan(self, args: dict, operator: str | None) -> dict:
        if self._running():
            raise PbdError("a run is in progress; stop it first")
        plan_id, version, plan = self._fetch(args)
        refusals = safety.check_plan(plan, self.limits, self.backend)
        if refusals:
            listed = "; ".join(str(r) for r in refusals[:5])
            more = f" (and {len(refusals) - 5} more)" if len(refusals) > 5 else ""
            self._update(state="error", reason=f"plan refused: {listed}{more}")
            raise PbdError(f"plan {plan_id} v{version} refused: {listed}{more}")
        # From here on the plan is read in format 3 (a format 1 or 2 plan is upgraded: it passed the check).
        plan = upgrade_plan(plan)
        transport = args.get("transport") or self.settings.transport
        if transport not in self.backend.transports:
            raise PbdError(f"transport must be {' or '.join(self.backend.transports)}, not {transport!r}")
        park_s = parked_seconds(args.get("park_s"))
        step_mode = bool(args.get("step_mode", False)) or park_s is not None
        if step_mode and transport not in self.backend.gated_transports:
            raise PbdError(f"single step needs the {' or '.join(self.backend.gated_transports)} transport (the "
                           f"controller's move gate); this load asks for {transport}")
        # Dry run, single step and slower speeds only take from the checked plan (pbdcell.robot.run_options).
        options = {"dry_run": bool(args.get("dry_run", False)) or step_mode, "speed_percent": args.get("speed_percent"),
                   "step_mode": step_mode}
        plan = with_run_options(plan, **options)
        records = self._records_for(plan)
        run_id = self.runlog.new_run(plan_id, version, transport, operator, plan)
        with self._lock:
            self._plan, self._records = plan, records
        self.interlock.disarm()
        self.interlock.reset()
        self._update(state="loaded", transport=transport, plan_id=plan_id, plan_version=version, run_id=run_id,
                     executed=0, count=len(plan["moves"]), reason=None, step_mode=step_mode, step_waiting=None,
                     dry_run=options["dry_run"], arc_restarts=[], park_s=park_s)
        self._set_clear(self.interlock.cell_clear)  # a clearance declared before loading is this run's
        process = "arc sequence" if self._arc_sequence(plan) else "torch on / off"
        self.runlog.event(run_id, {"state": "loaded", "operator": operator, "process": process, **options,
                                   "park_s": park_s})
        parked = f"parked {park_s:g} s at each move" if park_s is not None else ""
        how = ", ".join(word for word, on in (("single step", step_mode and park_s is None), (parked, bool(parked)),
                                              ("dry run, torch off", options["dry_run"])) if on)
        self.note("event", "plan_loaded", f"plan {plan_id} v{version} loaded, {len(plan['moves'])} moves, "
                  f"{process}" + (f" ({how})" if how else ""), operator)
        return {"run_id": run_id, "moves": len(plan["moves"]), "transport": transport, "process": process, **options,
                "park_s": park_s}

    def declare_clear(self, args: dict, operator: str | None) -> dict:
        self._set_clear(bool(args.get("clear", True)))
        self._log_event("cell_clear" if args.get("clear", True) else "cell_occupied", operator)
        self.note("event", "interlock", "cell declared clear" if args.get("clear", True) else "cell declared not clear",
                  operator)
        self.publish(self.snapshot())
        return {"cell_clear": bool(args.get("clear", True))}

    def arm(self, args: dict, operator: str | None) -> dict:
        if self.state["state"] not in ("loaded", "halted"):
            raise PbdError(f"nothing to arm: state is {self.state['state']} (load a plan first)")
        self.interlock.arm()     # refused (InterlockError) while the cell is not declared clear
        self.interlock.reset()
        self._log_event("armed", operator)
        self.note("event", "interlock", "armed", operator)
        self.publish(self.snapshot())
        return {"armed": True}

    def disarm(self, args: dict, operator: str | None) -> dict:
        running = self._running()
        self.interlock.disarm()
        self._log_event("disarmed", operator)
        self.note("event", "hold" if running else "interlock", "hold: disarmed during the run" if running
                  else "disarmed", operator)
        self.publish(self.snapshot())
        return {"armed": False}

    def start(self, args: dict, operator: str | None) -> dict:
        if self._running():
            raise PbdError("already running")
        if self.state["state"] not in ("loaded", "halted") or self._records is None:
            raise PbdError(f"no plan loaded (state {self.state['state']})")
        if not self.interlock.motion_permitted:
            raise PbdError(f"motion not permitted: {self.interlock.why_not()}")
        self._log_event("start", operator)
        self.note("event", "run_started", f"run of {self.state['plan_id']} v{self.state['plan_version']} started"
                  + (" in single step" if self.state["step_mode"] else ""), operator)
        self._runner = threading.Thread(target=self._run, name="run", daemon=True)
        self._runner.start()
        return {"run_id": self.state["run_id"]}

    def stop(self, args: dict, operator: str | None) -> dict:
        self.interlock.request_stop()
        self._log_event("stop", operator)
        self.note("event", "stop", "stop pressed" + ("" if self._running() else " (no run in progress)"), operator)
        return {"stopping": self._running()}

    def step(self, args: dict, operator: str | None) -> dict:
        client = self._client
        if not self._running() or client is None or not self.state["step_mode"]:
            raise PbdError("no run in single step: load the plan with single step, then start it")
        client.step()   # a PbdError (the run is not in single step) is the command's refusal
        move = self.state["step_waiting"] or self.state["executed"] + 1
        self._update(step_waiting=None)  # released: the arm leaves its rest now, not when the move is done
        self._log_event(f"step {move}", operator)
        self.note("event", "step", f"step: move {move} of {self.state['count']} released", operator)
        return {"move": move}

    def set_override(self, args: dict, operator: str | None) -> dict:
        percent = args.get("percent")
        if isinstance(percent, bool) or not isinstance(percent, (int, float)) or not 1 <= percent <= 100:
            raise PbdError(f"percent must be 1 to 100, got {percent!r}")
        percent = int(round(percent))
        if self.state["transport"] not in self.backend.gated_transports:
            raise PbdError(f"a live speed override needs the {' or '.join(self.backend.gated_transports)} transport "
                           "(the controller's move gate)")
        was = self.state["override_percent"]
        client = self._client
        if client is not None and self._running():
            client.set_override(percent)
        self._update(override_percent=percent)
        self._log_event(f"speed override {percent} %", operator)
        self.note("event", "speed_override", f"speed override {percent} % (was {was} %)", operator)
        return {"override_percent": percent}

    def acknowledge(self, args: dict, operator: str | None) -> dict:
        alarm_id = args.get("id")
        if isinstance(alarm_id, bool) or not isinstance(alarm_id, int):
            raise PbdError(f"id must be an alarm number, got {alarm_id!r}")
        entry = self.alarms.acknowledge(alarm_id, operator)
        self.publish_alarms(self.alarm_snapshot())
        self.publish(self.snapshot())
        return entry

    def alarm_list(self, args: dict, operator: str | None) -> dict:
        return self.alarm_snapshot()

    def status(self, args: dict, operator: str | None) -> dict:
        return self.snapshot()

    def runs(self, args: dict, operator: str | None) -> list:
        return self.runlog.runs()

    def run_events(self, args: dict, operator: str | None) -> list:
        return self.runlog.events(str(args.get("id")))

    def pen_trace(self, args: dict, operator: str | None) -> dict:
        run_id = args.get("id")
        trace = self.runlog.trace(str(run_id) if run_id else None)
        if trace is None:
            raise PbdError(f"no pen trace stored for {run_id}" if run_id else "no run has left a pen trace yet")
        return trace

    def on_pen_trace(self, trace: dict) -> None:
        """The simulated controller's trace at a run's end: stored with the run it belongs to."""
        run_id = self.state["run_id"]
        if run_id:
            self.runlog.store_trace(run_id, trace)

    # -- the run itself, on its own thread
    def _running(self) -> bool:
        return self._runner is not None and self._runner.is_alive()

    def _on_event(self, event: dict) -> None:
        state = event.get("state")
        fields = {}
        if state == "connected":
            fields["connected"] = True
        elif state == "disconnected":
            fields["connected"] = False
        elif state == "program_loaded":
            fields["state"] = "running"
        elif state == "executing":
            fields.update(state="running", executed=int(event.get("executed", 0)))
        elif state == "waiting":
            fields.update(state="waiting", reason=event.get("reason"))
        elif state == "step_wait":
            fields.update(step_waiting=int(event.get("seq", 0)))
        elif state == "arc_restart":
            restart = {"seq": int(event.get("seq", 0)), "seam": self._seam_of(event.get("seq")),
                       "restarts": int(event.get("restarts", 0))}
            fields["arc_restarts"] = [*self.state.get("arc_restarts", []), restart]
        elif state in FINAL_STATES:
            fields.update(state=state, reason=self._name_seam(event), step_waiting=None)
            if state == "done":
                fields["executed"] = self.state["count"]
        if state == "executing":
            fields["step_waiting"] = None
        if fields:
            self._update(**fields)
        if state not in ("executing", "step_wait"):  # progress is on the bus; the log keeps what matters afterwards
            self.runlog.event(self.state["run_id"], event)
        self._note_run_event(state, event)
        if state == "step_wait":  # after the state says so: the release checks the move still waits
            self._release_after_park(int(event.get("seq", 0)))

    def _note_run_event(self, state: str | None, event: dict) -> None:
        reason = event.get("reason")
        if state == "done":
            self.note("event", "run_finished", f"run finished: {self.state['count']} moves done")
        elif state == "halted" and event.get("confirmed") is False:
            self.note("alarm", "stop_unconfirmed",
                      f"run ended after move {event.get('last_executed', self.state['executed'])}: {reason}")
        elif state == "halted":
            asked = self.interlock.stop_requested or not self.interlock.armed or not self.interlock.cell_clear
            self.note("event" if asked else "alarm", "run_halted",
                      f"run halted after move {event.get('last_executed', self.state['executed'])}: {reason}")
        elif state == "stalled":
            self.note("alarm", "controller_silent",
                      f"the controller has sent nothing for {event.get('silent_s')} s while move {event.get('seq')} "
                      f"can take at most {event.get('bound_s')} s: its program may be paused there (a motion alarm, "
                      f"a HOLD on the pendant); see the teach pendant, Stop ends the run")
        elif state == "error":
            self.note("alarm", "controller_fault", f"run failed at move {event.get('seq', '?')}: {self._name_seam(event)}")
        elif state == "disconnected":
            self.note("alarm", "link_lost", f"link to the controller lost after move {event.get('last_executed')}")
        elif state == "waiting":
            self.note("event", "waiting", f"waiting: {reason}")
        elif state == "arc_restart":
            seam = self._seam_of(event.get("seq"))
            self.note("alarm", "arc_restart", f"arc lost on seam {seam!r} (move {event.get('seq')}): the seam was "
                      f"struck again with the overlap (restart {event.get('restarts')} on this seam); check the weld there")

    def _release_after_park(self, seq: int) -> None:
        """A parked run (load with park_s) releases each move itself once the arm has rested park_s at
        the move before (a robot-assisted session measures the tool there); the first move at once."""
        park_s = self.state.get("park_s")
        if park_s is None:
            return
        timer = threading.Timer(0.0 if seq <= 1 else park_s, self._release_parked, args=(seq,))
        timer.daemon = True
        timer.start()

    def _release_parked(self, seq: int) -> None:
        client = self._client
        # Stop, a disarm or the run's end since the wait began: nothing to release.
        if client is None or not self._running() or self.state.get("step_waiting") != seq:
            return
        if not self.interlock.motion_permitted:
            return
        try:
            client.step()
        except PbdError as error:
            self.note("alarm", "park_release", f"the parked run could not release move {seq}: {error}")
            return
        self._update(step_waiting=None)  # the rest ends here: whoever measures it stops now

    def _seam_of(self, seq):
        plan = self._plan
        if not isinstance(seq, int) or plan is None or not 1 <= seq <= len(plan["moves"]):
            return None
        return plan["moves"][seq - 1].get("seam")

    def _name_seam(self, event: dict):
        """A controller's error on a weld move names the seam (the operator knows seams, not moves)."""
        reason, seq = event.get("reason"), event.get("seq")
        plan = self._plan
        if event.get("state") != "error" or not isinstance(seq, int) or plan is None or not 1 <= seq <= len(plan["moves"]):
            return reason
        seam = plan["moves"][seq - 1].get("seam")
        return f"seam {seam!r} (move {seq}): {reason}" if seam is not None else reason

    def _run(self) -> None:
        self._update(state="running", reason=None)
        try:
            self._client = self.backend.connect(self.state["transport"], self._records, self.settings.controller(),
                                                self.interlock, self._on_event, step_mode=self.state["step_mode"],
                                                override_percent=self.state["override_percent"])
            self._client.run()
        except PbdError as error:
            self._on_event({"state": "error", "reason": str(error)})
        finally:
            # Every run is armed and declared clear on its own: once a run ends (done, halted or in
            # error) somebody may walk in to look, so the clearance ends with it.
            self.interlock.disarm()
            self._set_clear(False)
            self._log_event("clearance ended with the run", None)
            self._client = None
            self.note("event", "interlock", "clearance ended with the run: declare the cell clear and arm again")

    def _log_event(self, what: str, operator: str | None) -> None:
        if self.state["run_id"]:
            self.runlog.event(self.state["run_id"], {"state": what, "operator": operator})


PARK_S_MAX = 60.0


def parked_seconds(value) -> float | None:
    """load_plan's park_s: None (not parked), or seconds in (0, PARK_S_MAX]."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < float(value) <= PARK_S_MAX:
        raise PbdError(f"park_s must be a number of seconds above 0 and at most {PARK_S_MAX:g}, not {value!r}")
    return float(value)


def refusals_noted(gateway: Gateway, name: str):
    """A command whose refusal (bad state, interlock, a plan refused) is an alarm in the log."""
    handler = getattr(gateway, name)

    def noted(args: dict, operator: str | None):
        try:
            return handler(args, operator)
        except PbdError as error:
            gateway.note("alarm", "refused", f"{name.replace('_', ' ')} refused: {error}", operator)
            raise
    return noted


@service_main("robot-gateway")
def main(argv: list[str]) -> int:
    settings, bus, _ = service_settings("robot-gateway", GatewaySettings, argv, description=__doc__)
    runlog = open_state(RunLog, settings.db_path)
    with running("robot-gateway", bus) as svc:
        states = svc.publisher(TOPICS["robot_state"], latched=True)
        alarm_topic = svc.publisher(TOPICS["robot_alarms"], latched=True)
        gateway = Gateway(svc, settings, runlog, states.send, alarm_topic.send)
        svc.subscribe(TOPICS["pen_trace"], gateway.on_pen_trace)
        alarm_topic.send(gateway.alarm_snapshot())   # what the log held before this start
        for name in ("load_plan", "declare_clear", "arm", "disarm", "start", "stop", "step", "set_override"):
            svc.command(name, refusals_noted(gateway, name))
        for name in ("check_plan", "status", "runs", "run_events", "pen_trace", "acknowledge"):
            svc.command(name, getattr(gateway, name))
        svc.command("alarms", gateway.alarm_list)
        svc.every(0.5, lambda: states.send(gateway.snapshot()))
        svc.wait()
        if gateway._running():
            gateway.interlock.request_stop()  # a gateway going away halts the robot
            gateway._runner.join(timeout=5.0)
    runlog.db.close()
    return 0

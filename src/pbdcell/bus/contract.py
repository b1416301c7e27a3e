"""The bus contract: every key expression, its schema, rate and publisher.

This module is the single source of `docs/topics.md` (`python -m pbdcell.bus.contract`
writes it; a test checks that the page matches). Keys live under a per-cell prefix
`pbd/<cell-id>/`, then the *owning service*, so an access-control rule "capture may
publish only its own keys" is one key expression: `pbd/*/capture/**`.

Conventions
- streams:   pbd/<cell>/<service>/<stream>
- commands:  pbd/<cell>/<service>/cmd/<command>   (queryables of the owning service)
- health:    pbd/<cell>/health/<service>          (liveliness tokens)
Bump CONTRACT_VERSION for any incompatible change (a schema's major version, a key).
"""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass

from pbdcell.bus.packed import pack_int32, pack_vec3
from pbdcell.bus.schema import Field, Schema

CONTRACT_VERSION = 3  # 2: pbdcell.mocap.frame v2 (packed marker arrays); 3: calibration.frame v2, sim.scenario v2
# (user frame names), robot.tcp v2 (orientation_zyz_deg)
PREFIX = "pbd"
_CELL_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,62}$")


def check_cell_id(cell_id: str) -> str:
    if not _CELL_ID.match(cell_id):
        raise ValueError(f"cell id {cell_id!r}: use 1-63 lower-case letters, digits, '-' or '_'")
    return cell_id


@dataclass(frozen=True)
class Topic:
    key: str  # template with {cell}
    schema: Schema
    publisher: str
    rate: str
    doc: str
    # Latched: the publisher also answers a query on the key with its last message (late joiners).
    latched: bool = False

    def key_for(self, cell_id: str) -> str:
        return self.key.format(cell=check_cell_id(cell_id))


def health_key(cell_id: str, service: str) -> str:
    return f"{PREFIX}/{check_cell_id(cell_id)}/health/{service}"


def command_key(cell_id: str, service: str, command: str) -> str:
    return f"{PREFIX}/{check_cell_id(cell_id)}/{service}/cmd/{command}"


def cell_key(cell_id: str, rest: str = "**") -> str:
    return f"{PREFIX}/{check_cell_id(cell_id)}/{rest}"


_RIGID_BODY_DOC = (
    "list of {id: int, position_mm: [x,y,z], orientation_xyzw: [qx,qy,qz,qw], "
    "mean_error_mm: float, tracking_valid: bool}"
)

_FRAME_HEAD = (
    Field("seq", "int", "capture's own counter, +1 per published frame; a jump means frames lost on the bus"),
    Field("frame", "int", "Motive's frame number"),
    Field("source", "str", "natnet | replay | sim"),
    Field("mocap_timestamp_s", "float", "Motive's timestamp (s since its start); null on NatNet 2.5", nullable=True),
    Field("receive_time_ns", "int", "wall clock (Unix ns) when capture read the datagram"),
    Field("latency_s", "float", "Motive's system latency, camera exposure to transmit (NatNet >= 3.0)", nullable=True),
)

MOCAP_FRAME_V1 = Schema(
    "pbdcell.mocap.frame", 1, "Version 1 of the frame: marker positions as nested lists.",
    (
        *_FRAME_HEAD,
        Field("markers_mm", "vec3_list", "every marker position of the frame (labeled and unlabeled)"),
        Field("marker_ids", "list", "NatNet marker id per marker (model << 16 | marker), 0 if none"),
        Field("rigid_bodies", "list", _RIGID_BODY_DOC),
    ),
)


def _frame_from_v1(message: dict) -> dict:
    return {**message, "v": 2, "markers_mm": pack_vec3(message["markers_mm"]),
            "marker_ids": pack_int32(message["marker_ids"])}


def _same_marker_count(message: dict) -> str | None:
    markers, ids = len(message["markers_mm"]) // 24, len(message["marker_ids"]) // 4
    return None if markers == ids else f"{markers} markers but {ids} marker ids"


MOCAP_FRAME = Schema(
    "pbdcell.mocap.frame", 2,
    "One motion-capture frame, positions in mm in the mocap frame (Motive: Y up). Marker positions and ids "
    "are packed arrays (read them with np.frombuffer, or pbdcell.mocap.frame_markers). Subscribers still read "
    "v1 (lists; upgraded on arrival) until contract version 4.",
    (
        *_FRAME_HEAD,
        Field("markers_mm", "packed_vec3", "every marker position of the frame (labeled and unlabeled): "
              "N rows of float64 x, y, z, little-endian (24 bytes a marker)"),
        Field("marker_ids", "packed_int32", "NatNet marker id per marker (model << 16 | marker), 0 if none: "
              "N int32, little-endian, in the rows' order"),
        Field("rigid_bodies", "list", _RIGID_BODY_DOC),
    ),
    reads=((MOCAP_FRAME_V1, _frame_from_v1),),
    consistent=_same_marker_count,
)

CAPTURE_STATUS = Schema(
    "pbdcell.capture.status", 1, "Capture health and counters.",
    (
        Field("source", "str", "natnet | replay | sim"),
        Field("connected", "bool", "the server answered (always true for replay and sim)"),
        Field("server", "dict", "{app_name, app_version, natnet_version} from SERVERINFO", nullable=True),
        Field("natnet_version", "list", "[major, minor] decoding in force", nullable=True),
        Field("packets", "int", "datagrams received"),
        Field("frames", "int", "frames published"),
        Field("bad_packets", "int", "datagrams counted and skipped"),
        Field("bad_packet_reasons", "dict", "{reason: count}"),
        Field("gaps", "int", "Motive frame numbers never received"),
        Field("skipped_before_handshake", "int", "multicast frames that came before SERVERINFO gave the version"),
        Field("frame_rate_hz", "float", "measured over the last second"),
        Field("latency_ms_p50", "float", "receive-to-publish plus Motive latency, median of the last second", nullable=True),
        Field("peer", "str", "natnet: the server capture accepts datagrams from, address:command port", required=False,
              nullable=True),
        Field("foreign_packets", "int", "datagrams not from the server, dropped undecoded", required=False),
        Field("foreign_packet_reasons", "dict", "{foreign_address | foreign_port | foreign_group | "
              "foreign_interface: count}", required=False),
        Field("out_of_sequence", "dict", "{reason: count} of frames dropped because they do not continue Motive's "
              "sequence: repeated, backwards, jump, time_backwards, time_jump (docs/natnet-codec.md)", required=False),
        Field("sequence_restarts", "int", "new frame sequences that took over (Motive restarted, a take started, "
              "looped or was scrubbed)", required=False),
        Field("frames_held", "int", "frames of a new sequence waiting to be confirmed", required=False),
        Field("motive_recording", "bool", "Motive is recording a take (frame params); null before a frame says, "
              "always on NatNet 2.5", required=False, nullable=True),
        Field("motive_edit_mode", "bool", "Motive is in Edit mode, playing back a recorded take, not live cameras "
              "(frame params); null as motive_recording. The planner refuses to record then unless asked",
              required=False, nullable=True),
        Field("warnings", "list", "warnings for the operator, e.g. a NatNet version newer than the newest known, "
              "decoded as that one", required=False),
    ),
)

MOCAP_MODELS = Schema(
    "pbdcell.mocap.models", 1, "Motive's model definitions (rigid bodies, marker sets), as decoded from NAT_MODELDEF.",
    (
        Field("natnet_version", "list", "[major, minor] of the server"),
        Field("descriptions", "list", "the decoded descriptions, see docs/natnet-codec.md"),
    ),
)

TIP_POSE = Schema(
    "pbdcell.tracker.tip", 1, "The pointer's tip-ball centre and orientation, mm in the mocap frame.",
    (
        Field("seq", "int", "tracker's own counter"),
        Field("frame", "int", "Motive's frame number the pose comes from"),
        Field("mocap_timestamp_s", "float", "copied from the frame", nullable=True),
        Field("receive_time_ns", "int", "copied from the frame: when capture read the datagram"),
        Field("tip_mm", "vec3", "tip-ball centre"),
        Field("orientation_xyzw", "quat", "pointer frame to mocap frame"),
        Field("residual_mm", "float", "RMS marker fit residual"),
        Field("quality", "float", "1 = perfect fit, 0 = at the rejection threshold"),
        Field("method", "str", "markers | rigid_body"),
        Field("fixture_shift_mm", "vec3", "the drift check's correction, already subtracted from tip_mm: how far the "
              "static fixture's markers seem to have moved since the reference (absent while the tracker has none)",
              required=False),
        Field("fixture_reference", "str", "the fixture reference tip_mm is corrected to; a user frame calibrated "
              "against another one is stale", required=False),
    ),
)

TRACKER_STATUS = Schema(
    "pbdcell.tracker.status", 1, "Tracker health and counters.",
    (
        Field("model", "str", "pointer model name"),
        Field("frames", "int", "frames received"),
        Field("tips", "int", "tip poses published"),
        Field("rejected", "dict", "{reason: count} of frames where the model did not fit"),
        Field("rate_hz", "float", "tip poses per second over the last second"),
        Field("drift_check", "dict", "{state: off | taking_reference | referenced | fixture_not_seen, reference_id, "
              "taken_time_ns, reference_markers, markers_seen, frames_without_fixture, shift_mm, steps} (docs/tracking.md)", required=False),
    ),
)

USER_FRAME_V1 = Schema(
    "pbdcell.calibration.frame", 1, "Version 1 of the user frame: `origin`, `rotation` (mocap mm, R_mocap_from_user).",
    (
        Field("calibration_id", "str", "the stored calibration it comes from"),
        Field("origin", "vec3", "user-frame origin in mocap coordinates, mm"),
        Field("rotation", "mat3", "row-major; columns are the user X, Y, Z axes in mocap coordinates"),
        Field("frame", "dict", "the whole frame file (format 1)"),
        Field("since_ns", "int", "wall clock when it became current"),
    ),
)


def _user_frame_from_v1(message: dict) -> dict:
    out = {key: value for key, value in message.items() if key not in ("origin", "rotation")}
    # `frame` is a frame document with its own format number: load_frame reads formats 1 and 2.
    return {**out, "v": 2, "origin_mocap_mm": message["origin"], "R_mocap_from_user": message["rotation"]}


USER_FRAME = Schema(
    "pbdcell.calibration.frame", 2,
    "The user frame in force: p_mocap = origin_mocap_mm + R_mocap_from_user @ p_user (mm). "
    "Subscribers still read v1 (`origin`, `rotation`; renamed on arrival) until contract version 4.",
    (
        Field("calibration_id", "str", "the stored calibration it comes from"),
        Field("origin_mocap_mm", "vec3", "user-frame origin in mocap coordinates, mm"),
        Field("R_mocap_from_user", "mat3", "row-major; columns are the user X, Y, Z axes in mocap coordinates"),
        Field("frame", "dict", "the whole frame file, format 2 (v1 messages: format 1): uncertainty, diagnostics (docs/calibration.md)"),
        Field("since_ns", "int", "wall clock when it became current"),
    ),
    reads=((USER_FRAME_V1, _user_frame_from_v1),),
)

ACQUISITION = Schema(
    "pbdcell.calibration.acquisition", 1, "Live feedback while an edge is being traced.",
    (
        Field("edge", "str", "x | y", nullable=True),
        Field("purpose", "str", "calibrate | verify", nullable=True),
        Field("active", "bool", "collecting now"),
        Field("points", "dict", "{x, y, verify_x, verify_y}: points collected per buffer"),
        Field("strokes", "dict", "{x, y, verify_x, verify_y}: strokes in each buffer (an edge traced again "
              "with add_stroke adds one)", required=False),
        Field("span_mm", "float", "distance between the extreme points of the active buffer"),
        Field("last_tip_mm", "vec3", "latest tip", nullable=True),
        Field("robot_session", "dict", "{session_id, robot_state, executed, tips, kept, keep_error}: the "
              "robot-assisted session being recorded (session_id null before one); kept false while the "
              "calibrator's database refuses its writes, keep_error says why", required=False),
    ),
)

RECORDING = Schema(
    "pbdcell.planner.recording", 1, "The demonstration being recorded, while it is.",
    (
        Field("recording", "bool", "a demonstration is being recorded"),
        Field("demonstration_id", "str", "its id", nullable=True),
        Field("samples_stored", "int", "tip samples committed to storage (acknowledged)"),
        Field("duration_s", "float", "recorded time so far"),
        Field("calibration_id", "str", "the calibration in force", nullable=True),
        Field("seam_open", "bool", "a seam was started from the UI and not yet stopped"),
        Field("samples_pending", "int", "samples received, not yet stored (kept and retried while writes fail)",
              required=False),
        Field("samples_lost", "int", "samples dropped because too many waited: the demonstration "
              "will end done_with_gap", required=False),
        Field("storage_error", "str", "why samples cannot be stored now (disk full, read-only...); "
              "null while writes succeed", required=False, nullable=True),
    ),
)

PLAN_ANNOUNCEMENT = Schema(
    "pbdcell.planner.plan", 1, "A stored plan, announced when made (fetch it with the get_plan command).",
    (
        Field("plan_id", "str", "plan id (one per demonstration)"),
        Field("plan_version", "int", "1, 2, ... one per re-planning"),
        Field("demonstration_id", "str", "where it came from"),
        Field("calibration_id", "str", "the user frame it is expressed in", nullable=True),
        Field("moves", "int", "number of moves"),
        Field("seams", "list", "the plan's seam summaries (docs/plan-format.md)"),
        Field("warnings", "list", "planner warnings"),
    ),
)

ROBOT_STATE = Schema(
    "pbdcell.robot.state", 1, "The robot gateway's view of the controller and the run.",
    (
        Field("state", "str", "idle | loaded | waiting | running | done | halted | error"),
        Field("transport", "str", "ftp | socket"),
        Field("connected", "bool", "the controller answered on the transport in use"),
        Field("plan_id", "str", "the plan loaded", nullable=True),
        Field("plan_version", "int", "its version", nullable=True),
        Field("run_id", "str", "the current or last run", nullable=True),
        Field("executed", "int", "moves executed so far (the last one reported)"),
        Field("count", "int", "moves in the plan"),
        Field("cell_clear", "bool", "the cell is declared clear of people"),
        Field("armed", "bool", "an operator has armed the run"),
        Field("reason", "str", "why it halted, refused or failed", nullable=True),
        Field("step_mode", "bool", "single step: one move per Step, torch off, no blends", required=False),
        Field("step_waiting", "int", "single step: the move waiting for Step, at rest (null: none)",
              required=False, nullable=True),
        Field("dry_run", "bool", "the loaded run has the torch off on every move", required=False),
        Field("park_s", "float", "parked run: single step released by the gateway, the arm resting this long at the "
              "end of each move (null: not parked)", required=False, nullable=True),
        Field("override_percent", "int", "live speed override, 1-100 % of the planned speeds (socket transport)",
              required=False),
        Field("open_alarms", "int", "alarms in the log not yet acknowledged", required=False),
        Field("arc_restarts", "list", "this run's seam restarts after an arc loss, as the controller reported "
              "them (RESTART records): {seq: int, seam: str|null, restarts: int}", required=False),
    ),
)

ROBOT_ALARMS = Schema(
    "pbdcell.robot.alarms", 1, "The gateway's alarm and event log (durable, bounded), newest first.",
    (
        Field("entries", "list", "newest first, at most 50 plus every open alarm: {id: int, time_ns: int, "
                                 "severity: alarm | event, kind: str, message: str, run_id: str or null, "
                                 "operator: str or null, acknowledged_by: str or null, "
                                 "acknowledged_time_ns: int or null}"),
        Field("open_alarms", "int", "alarms not yet acknowledged"),
        Field("size", "int", "entries kept in the log"),
        Field("limit", "int", "the log's bound (the oldest events and acknowledged alarms go first)"),
    ),
)

ROBOT_TCP_V1 = Schema(
    "pbdcell.robot.tcp", 1, "Version 1 of the TCP: `orientation_zyz` (deg).",
    (
        Field("position_mm", "vec3", "TCP position, user frame"),
        Field("orientation_zyz", "vec3", "Comau ZYZ Euler angles, deg", nullable=True),
        Field("seq", "int", "the move just executed"),
        Field("process", "bool", "torch on during that move"),
    ),
)


def _tcp_from_v1(message: dict) -> dict:
    out = {key: value for key, value in message.items() if key != "orientation_zyz"}
    return {**out, "v": 2, "orientation_zyz_deg": message["orientation_zyz"]}


ROBOT_TCP = Schema(
    "pbdcell.robot.tcp", 2,
    "Tool-centre point of the (simulated) controller, robot user frame. "
    "Subscribers still read v1 (`orientation_zyz`; renamed on arrival) until contract version 4.",
    (
        Field("position_mm", "vec3", "TCP position, user frame"),
        Field("orientation_zyz_deg", "vec3", "Comau ZYZ Euler angles, deg", nullable=True),
        Field("seq", "int", "the move just executed"),
        Field("process", "bool", "torch on during that move"),
    ),
    reads=((ROBOT_TCP_V1, _tcp_from_v1),),
)

PEN_TRACE = Schema(
    "pbdcell.robot.pen_trace", 1, "Where the torch was on, as the simulated controller executed it (user frame).",
    (
        Field("points_mm", "vec3_list", "sampled tool path while the process output was on"),
        Field("moves", "int", "moves executed in the run"),
        Field("path_mm", "vec3_list", "the whole tool path, decimated"),
    ),
)

ARC_STATE = Schema(
    "pbdcell.robot.arc_state", 1, "The (simulated) welding power source's state, on each change.",
    (
        Field("state", "str", "off | igniting | burning | failed (ignition gave no arc) | lost (arc lost)"),
        Field("gas_on", "bool", "the gas valve is open"),
        Field("seam", "int", "the seam number (1..k of the plan's records) selected on the source"),
        Field("t_s", "float", "controller clock, s"),
        Field("position_mm", "vec3", "torch position, user frame"),
    ),
)

WELD_MADE = Schema(
    "pbdcell.robot.weld_made", 1, "The weld the (simulated) power source made in the last run (user frame).",
    (
        Field("beads", "list", "each stretch with the arc on: seam, schedule, t_on_s, t_off_s, ended, length_mm, "
                               "pre_flow_s, shielded, points_mm (decimated)"),
        Field("ignitions", "list", "each ignition: seam, t_s, established"),
        Field("events", "list", "arc losses and sequence slips: t_s, what"),
        Field("stops", "list", "moves cut short by the arc-loss or HOLD condition: seq, t_s, position_mm"),
    ),
)

SIM_TRUTH = Schema(
    "pbdcell.sim.truth", 1, "Ground truth of the simulated Motive, per frame (simulation only).",
    (
        Field("frame", "int", "the NatNet frame number it belongs to"),
        Field("scenario", "str", "scenario name"),
        Field("tip_mm", "vec3", "true tip-ball centre, mocap frame"),
        Field("phase", "str", "air | rest | x_line | y_line | seam | transfer"),
        Field("seam", "str", "seam id while tracing one", nullable=True),
    ),
)

SIM_SCENARIO_V1 = Schema(
    "pbdcell.sim.scenario", 1, "Version 1: the truth's user frames as `origin_mm`, `rotation`.",
    (
        Field("scenario", "str", "scenario name"),
        Field("started_frame", "int", "first NatNet frame of this scenario"),
        Field("truth", "dict", "user frame, seams, phases, noise model, seed (see docs/simulation.md)"),
    ),
)


def _truth_frame_from_v1(frame: dict) -> dict:
    out = {key: value for key, value in frame.items() if key not in ("origin_mm", "rotation", "rotation_is")}
    return {**out, "origin_mocap_mm": frame.get("origin_mm"), "R_mocap_from_user": frame.get("rotation")}


def _scenario_from_v1(message: dict) -> dict:
    truth = dict(message["truth"])
    if isinstance(truth.get("user_frame"), dict):
        truth["user_frame"] = _truth_frame_from_v1(truth["user_frame"])
    if isinstance(truth.get("world"), dict) and isinstance(truth["world"].get("user_frame"), dict):
        truth["world"] = {**truth["world"], "user_frame": _truth_frame_from_v1(truth["world"]["user_frame"])}
    return {**message, "v": 2, "truth": truth}


SIM_SCENARIO = Schema(
    "pbdcell.sim.scenario", 2,
    "The scenario now playing and its full ground truth (simulation only); its user frames are "
    "`origin_mocap_mm`, `R_mocap_from_user`. Subscribers still read v1 (`origin_mm`, `rotation`; "
    "renamed on arrival) until contract version 4.",
    (
        Field("scenario", "str", "scenario name"),
        Field("started_frame", "int", "first NatNet frame of this scenario"),
        Field("truth", "dict", "user frame, seams, phases, noise model, seed (see docs/simulation.md)"),
    ),
    reads=((SIM_SCENARIO_V1, _scenario_from_v1),),
)

COMMAND = Schema(
    "pbdcell.command", 1, "The payload of a query to pbd/<cell>/<service>/cmd/<command>.",
    (
        Field("args", "dict", "command arguments"),
        Field("operator", "str", "who asked (logged by the owner)", nullable=True),
    ),
)

REPLY = Schema(
    "pbdcell.reply", 1, "The reply to a command.",
    (
        Field("ok", "bool", "done as asked"),
        Field("error", "str", "why not, when ok is false", nullable=True),
        Field("result", "any", "command-specific result", nullable=True),
    ),
)

TOPICS: dict[str, Topic] = {
    "mocap_frames": Topic("pbd/{cell}/capture/frames", MOCAP_FRAME, "capture", "mocap rate (120 Hz V120:Trio, up to 1 kHz)",
                          "Every frame from Motive (or replay, or the in-process simulator), decoded."),
    "capture_status": Topic("pbd/{cell}/capture/status", CAPTURE_STATUS, "capture", "1 Hz", "Counters and connection."),
    "mocap_models": Topic("pbd/{cell}/capture/models", MOCAP_MODELS, "capture", "at start and when Motive's models change",
                          "Latched: a query on the key returns the last definitions.", latched=True),
    "tip_pose": Topic("pbd/{cell}/tracker/tip", TIP_POSE, "tracker", "mocap rate, frames that fit",
                      "The tip pose; frames where the pointer model does not fit are counted, not published."),
    "tracker_status": Topic("pbd/{cell}/tracker/status", TRACKER_STATUS, "tracker", "1 Hz", "Counters."),
    "user_frame": Topic("pbd/{cell}/calibrator/frame", USER_FRAME, "calibrator", "at start and on change",
                        "Latched: a query on the key returns the frame in force.", latched=True),
    "calibration_acquisition": Topic("pbd/{cell}/calibrator/acquisition", ACQUISITION, "calibrator", "2 Hz",
                                     "Live acquisition feedback for the guided X/Y-line procedure."),
    "recording": Topic("pbd/{cell}/planner/recording", RECORDING, "planner", "2 Hz", "Recording state."),
    "plan_announcements": Topic("pbd/{cell}/planner/plans", PLAN_ANNOUNCEMENT, "planner", "per plan",
                                "Latched: the newest plan.", latched=True),
    "robot_state": Topic("pbd/{cell}/robot-gateway/state", ROBOT_STATE, "robot-gateway", "on change and 2 Hz",
                         "Latched: connected, program loaded, executing move k of n, done, halted, error.", latched=True),
    "robot_alarms": Topic("pbd/{cell}/robot-gateway/alarms", ROBOT_ALARMS, "robot-gateway", "on change",
                          "Latched: alarms (acknowledged with the acknowledge command, by whom and when) and "
                          "events (run started and finished, stop, interlock, speed override).", latched=True),
    "robot_tcp": Topic("pbd/{cell}/sim-robot/tcp", ROBOT_TCP, "sim-robot", "per executed move",
                       "The simulated controller's tool position."),
    "pen_trace": Topic("pbd/{cell}/sim-robot/pen_trace", PEN_TRACE, "sim-robot", "at the end of a run",
                       "Latched: the 'felt-pen' trace of the last run, published before the controller reports "
                       "the run's end.", latched=True),
    "arc_state": Topic("pbd/{cell}/sim-robot/arc", ARC_STATE, "sim-robot", "on change",
                       "Latched: the power source's state (the arc live on the Run page).", latched=True),
    "weld_made": Topic("pbd/{cell}/sim-robot/weld", WELD_MADE, "sim-robot", "at the end of a run",
                       "Latched: the weld made in the last run (arc-on trace, ignitions, losses, restarts), published "
                       "before the controller reports the run's end.", latched=True),
    "sim_truth": Topic("pbd/{cell}/sim/truth", SIM_TRUTH, "sim", "mocap rate", "Ground truth per frame."),
    "sim_scenario": Topic("pbd/{cell}/sim/scenario", SIM_SCENARIO, "sim", "at each scenario start",
                          "Ground truth of the scenario now playing.", latched=True),
}

# Services that declare a liveliness token at pbd/<cell>/health/<service>.
SERVICES = ("capture", "tracker", "calibrator", "planner", "robot-gateway", "ui", "sim", "sim-robot")


def render_markdown() -> str:
    """docs/topics.md, generated from this module."""
    out = [
        "# The bus contract",
        "",
        f"Contract version **{CONTRACT_VERSION}**. Generated from `src/pbdcell/bus/contract.py` by",
        "`python -m pbdcell.bus.contract > docs/topics.md`; a test fails when this page and the code differ.",
        "",
        "## Conventions",
        "",
        "- Every key starts with `pbd/<cell-id>/`; the cell id is 1-63 of `a-z 0-9 - _`.",
        "- Streams: `pbd/<cell>/<service>/<stream>`, published only by the owning service.",
        "- Commands: `pbd/<cell>/<service>/cmd/<command>`, a queryable of the owning service; the query payload",
        "  is a `pbdcell.command` message, the reply a `pbdcell.reply` message.",
        "- Health: a liveliness token `pbd/<cell>/health/<service>` for as long as the service runs",
        f"  (services: {', '.join('`' + s + '`' for s in SERVICES)}).",
        "- Payloads: msgpack maps with `encoding=application/msgpack;<schema>.v<version>`. Every message carries",
        "  `schema` (name) and `v` (major version). Decoders accept unknown extra fields and refuse missing or",
        "  mistyped required ones, so adding an optional field is compatible; anything else bumps `v`.",
        "  A schema may go on reading an older `v` for a stated period (its section says): decoders upgrade",
        "  such a message to the current shape, so a subscriber sees one shape only.",
        "- Packed arrays (`packed_vec3`, `packed_int32`): msgpack bin, little-endian, row-major: float64",
        "  x, y, z per row (24 bytes) or one int32 per row; `np.frombuffer` reads them without a copy",
        "  (`pbdcell.bus.packed`).",
        "- Units: mm, degrees, seconds; wall-clock times in Unix nanoseconds (`*_time_ns`).",
        "- Services are Zenoh clients of the cell router with explicit endpoints; multicast scouting is off.",
        "",
        "## Topics",
        "",
        "| key | schema | publisher | rate | what |",
        "|---|---|---|---|---|",
    ]
    for topic in TOPICS.values():
        rate = topic.rate + (", latched" if topic.latched else "")
        out.append(f"| `{topic.key.replace('{cell}', '<cell>')}` | `{topic.schema.name}` v{topic.schema.version} "
                   f"| {topic.publisher} | {rate} | {topic.doc} |")
    out += ["", "## Schemas", ""]
    for schema in (*{t.schema.name: t.schema for t in TOPICS.values()}.values(), COMMAND, REPLY):
        out += [f"### `{schema.name}` v{schema.version}", "", schema.doc, "", "| field | type | what |", "|---|---|---|"]
        for f in schema.fields:
            kind = f.kind + (" or null" if f.nullable else "") + ("" if f.required else ", optional")
            out.append(f"| `{f.name}` | {kind} | {f.doc} |")
        for older, _ in schema.reads:
            changed = [f for f in older.fields if f not in schema.fields]
            out += ["", f"Also read: v{older.version}, with " + ", ".join(
                f"`{f.name}` {f.kind}" for f in changed) + " (upgraded on arrival)."]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(render_markdown())

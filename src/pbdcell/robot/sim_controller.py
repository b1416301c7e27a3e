"""Simulated Comau controller: it runs the resident PDL2 programs of `pdl2/` in the interpreter.

`pbd_lib`, the C5G or C4G `pbd_net` and the mode programs (`pbd_sock`, `pbd_file`, or both)
are parsed and executed by `pbdcell.pdl2.interp`. This module is the controller around
them (docs/pdl2.md, "The simulated controller"):

- `NETT:` LUNs are real TCP sockets. `DV_CNTRL(29, lun, port)` accepts on a listener bound
  when the controller starts (the program's port 5151 is whatever `tcp_port` is);
- `UD:` is the directory `root`; the FTP server (a real one, pyftpdlib) serves `UD:\\pbd\\`,
  where `pbd_file` looks for its plan;
- motion goes to the NS-16 model: NS-16 inverse kinematics for `POS_IN_RANGE` and every
  move, joint moves along their joint-space curve (`joint_motion`), linear and circular
  moves exact, `MOVEFLY ... ADVANCE` blended (`motion`), on a simulated clock (a move
  takes `duration * time_scale` of real time, at least `min_move_s`);
- the torch is `$DOUT[torch_output]` (set into `pbd_lib` as the installer would); the
  pen trace is where it was on;
- saved variables (no NOSAVE), the arm's position and joints live in
  `<root>/.controller-state.json`, so a restarted controller resumes its plan.

Events (`on_event` / `add_listener`, one dict each, key "event") come from what the programs
write and do: started, stopped, connected, disconnected (reason), program_loaded (READY
written), executing (a move starts), executed (PROGRESS written), done, halted (reason,
last_executed), error (seq, reason), paused (a PDL2 run-time error stopped a program).

`pbdcell sim-robot [--controller c5g|c4g] [--transport both|socket|ftp] [--ftp-port P]
[--tcp-port Q] [--root DIR] [--torch-output N] [--trace-out FILE] [--cell-profile ideal|paper]
[--weld-wiring FILE] [--fail-ignition SEAM:COUNT] [--lose-arc SEAM@MM] [--weld-scenario FILE]
[--weld-out FILE] [--link-delay-s S] [--motion-alarm-at-move SEQ]`; on `paper` the pen trace carries the real arm's errors (`robot.executed`).

The welding power source (`simulation.power_source`, a pure model) is wired to the I/O of the
cell's wiring file: the controller shell drives it from the outputs and the clock, and feeds
its arc-established input back; `weld_report()` is the weld it made.
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import socket
import sys
import tempfile
import threading
from importlib import resources
from pathlib import Path

import numpy as np
from pyftpdlib.authorizers import DummyAuthorizer
from pyftpdlib.handlers import FTPHandler
from pyftpdlib.ioloop import IOLoop
from pyftpdlib.servers import FTPServer

from pbdcell.errors import PbdError
from pbdcell.planning.orientation import quat_from_zyz
from pbdcell.planning.plan_schema_v3 import QUAT
from pbdcell.pdl2.interp import ControllerPort, Interpreter, MoveRequest, Shutdown
from pbdcell.pdl2.parser import parse
from pbdcell.pdl2.values import E_FILE_MISSING, E_LUN, E_MOTION, E_READ, JointPos, PdlRuntimeError, Position
from pbdcell.robot import motion, records, safety
from pbdcell.robot.comau import ComauArm
from pbdcell.robot.executed import executed_samples
from pbdcell.robot.joint_motion import CellKinematics, JointPath
from pbdcell.robot.kinematics import KinematicsError
from pbdcell.robot.sim_link import DelayedReceiver, receive_chunk
from pbdcell.simulation.power_source import PowerSource, PowerSourceFaults
from pbdcell.welding.wiring import WeldWiring, load_wiring

HOST = "127.0.0.1"
STATE_FILE = ".controller-state.json"
FTP_USER, FTP_PASSWORD = "pbd", "pbd"
RESIDENT_PORT = 5151          # ki_port of pbd_sock
PLAN_FOLDER = "pbd"           # UD:\pbd\ (pdl2/README.md: where the programs and plan files live)
DEFAULT_PLAN_NAME = "pbdplan" # the gateway's default plan_name
DEFAULT_TORCH_OUTPUT = 21
DELAY_FLOOR_S = 0.02          # a DELAY never takes less real time than this (no busy polling loops)
IPO_STEP_S = 0.002            # the motion model's interpolation step while a move scans ports (C5G: 2 ms)

log = logging.getLogger("pbdcell.sim_robot")


class SimControllerError(PbdError):
    """The simulated controller cannot start (port in use, root not writable, programs not loadable)."""


def resident_sources(controller: str = "c5g") -> dict[str, str]:
    """File name -> text of the resident programs for a C5G or C4G (shipped as package data)."""
    if controller not in ("c5g", "c4g"):
        raise SimControllerError(f"controller must be c5g or c4g, not {controller!r}")
    override = os.environ.get("PBD_PDL2_DIR")   # another copy of pdl2/ (an installer's edit, mutation tests)
    folder = Path(override) if override else resources.files("pbdcell") / "data" / "pdl2"
    return {name: (folder / name).read_text(encoding="ascii")
            for name in ("pbd_lib.pdl", f"{controller}/pbd_net.pdl", "pbd_sock.pdl", "pbd_file.pdl")}


class _Recorder:
    """Splits what a program writes into lines and reports each decoded record before it is delivered."""

    def __init__(self, controller: "SimController", mode: str):
        self.controller, self.mode, self.pending = controller, mode, ""

    def lines(self, text: str) -> None:
        self.pending += text
        *complete, self.pending = self.pending.split("\n")
        for line in complete:
            try:
                record = records.decode(line)
            except records.RecordError:
                continue
            self.controller._record_written(record, self.mode)


class _SocketLun:
    """A `NETT:` LUN: a TCP server socket accepted by DV_CNTRL(29), read in text mode."""

    def __init__(self, controller: "SimController"):
        self.controller = controller
        self.connection: socket.socket | None = None
        self.buffer = b""
        self.recorder = _Recorder(controller, "socket")
        self.delayed: DelayedReceiver | None = None

    def accept(self) -> None:
        self.connection = self.controller._accept()
        self.buffer = b""
        delay_s = self.controller.link_delay_s
        self.delayed = DelayedReceiver(self.connection, delay_s) if delay_s > 0 else None

    def _fill(self) -> None:
        if self.connection is None:
            raise PdlRuntimeError(E_READ, "READ on a NETT: LUN with no connection")
        if self.delayed is not None:
            data, waited_s = self.delayed.take(self.controller.poll)
            if waited_s:
                self.controller._read_waited(waited_s)
            if not data:
                self.disconnect("link lost")
                raise PdlRuntimeError(E_READ, "the peer closed the connection")
            self.buffer += data
            return
        while True:
            self.controller.poll()
            data = receive_chunk(self.connection)
            if data is None:
                continue
            if not data:
                self.disconnect("link lost")
                raise PdlRuntimeError(E_READ, "the peer closed the connection")
            self.buffer += data
            return

    def read_word(self) -> str:
        while True:
            stripped = self.buffer.lstrip(b" \t\r")
            if stripped.startswith(b"\n"):
                raise PdlRuntimeError(E_READ, "no more values on this line")
            end = next((i for i, b in enumerate(stripped) if b in b" \t\r\n"), None)
            if end is not None:
                self.buffer = stripped[end:]
                return stripped[:end].decode("ascii", "replace")
            self._fill()

    def read_line_end(self) -> None:
        while b"\n" not in self.buffer:
            self._fill()
        self.buffer = self.buffer.split(b"\n", 1)[1]

    def write(self, text: str) -> None:
        if self.connection is None:
            raise PdlRuntimeError(E_READ, "WRITE on a NETT: LUN with no connection")
        self.recorder.lines(text)
        try:
            self.connection.sendall(text.encode("ascii"))
        except OSError:
            self.disconnect("link lost")
            raise PdlRuntimeError(E_READ, "the peer closed the connection") from None

    def disconnect(self, reason: str = "closed by the program") -> None:
        if self.connection is not None:
            try:
                self.connection.close()
            finally:
                self.connection = None
                self.controller._emit("disconnected", reason=reason)

    def close(self) -> None:
        self.disconnect()


class _FileLun:
    """A `UD:` file: read whole at OPEN ('r'), or written through to disk line by line ('w', 'a')."""

    def __init__(self, controller: "SimController", path: Path, mode: str):
        self.path, self.mode = path, mode
        self.recorder = _Recorder(controller, "ftp")
        if mode == "r":
            try:
                self.data = path.read_bytes()
            except FileNotFoundError:
                raise PdlRuntimeError(E_FILE_MISSING, f"file {path.name} does not exist") from None
            except OSError as error:
                raise PdlRuntimeError(E_LUN, f"cannot open {path.name}: {error}") from None
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(b"") if mode == "w" else path.touch()
            self.data = b""

    def read_word(self) -> str:
        stripped = self.data.lstrip(b" \t\r")
        if not stripped or stripped.startswith(b"\n"):
            raise PdlRuntimeError(E_READ, "end of file" if not stripped else "no more values on this line")
        end = next((i for i, b in enumerate(stripped) if b in b" \t\r\n"), len(stripped))
        self.data = stripped[end:]
        return stripped[:end].decode("ascii", "replace")

    def read_line_end(self) -> None:
        if b"\n" not in self.data:
            if self.data.strip():
                raise PdlRuntimeError(E_READ, "end of file inside a line")
            self.data = b""
            return
        self.data = self.data.split(b"\n", 1)[1]

    def write(self, text: str) -> None:
        if self.mode == "r":
            raise PdlRuntimeError(E_LUN, f"{self.path.name} is open for reading")
        self.recorder.lines(text)
        with self.path.open("ab") as handle:
            handle.write(text.encode("ascii"))

    def close(self) -> None:
        pass


class SimController(ControllerPort):
    """An embeddable simulated controller. Ports 0 pick free ones; read `ftp_port`/`tcp_port`."""

    def __init__(self, root: str | Path, ftp_port: int = 0, tcp_port: int = 0,
                 limits: safety.Limits = safety.Limits(), time_scale: float = 0.0,
                 min_move_s: float = 0.0, on_event=None, *, host: str = HOST,
                 ftp_user: str = FTP_USER, ftp_password: str = FTP_PASSWORD, controller: str = "c5g",
                 transport: str = "both", plan_name: str = DEFAULT_PLAN_NAME,
                 torch_output: int = DEFAULT_TORCH_OUTPUT, wiring: WeldWiring | None = None,
                 power_faults: PowerSourceFaults = PowerSourceFaults(), ignition_time_s: float = 0.1,
                 ipo_step_s: float = IPO_STEP_S, cell_profile=None, link_delay_s: float = 0.0,
                 motion_alarm_moves=()):
        if transport not in ("both", "socket", "ftp"):
            raise SimControllerError(f"transport must be both, socket or ftp, not {transport!r}")
        self.host, self._ftp_credentials = host, (ftp_user, ftp_password)
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.limits, self.kind, self.transport = limits, controller, transport
        self.plan_name, self.torch_output = plan_name, int(torch_output)
        # the real cell's robot errors on the pen trace (pbdcell.simulation.realcell); None: exact
        self.cell_profile = cell_profile
        self.time_scale, self.min_move_s = float(time_scale), float(min_move_s)
        self._listeners = [on_event] if on_event else []
        self._requested_ports = (ftp_port, tcp_port)
        self._stopping = threading.Event()
        self._held = threading.Event()
        self._state_lock = threading.Lock()
        self._trace_lock = threading.Lock()
        self._runs: list[dict] = []
        self._new_run = True
        self._cell = CellKinematics(limits.user_frame_in_base, limits.tool_in_flange, limits.joint_limits)
        self._outputs: dict[tuple, bool] = {}
        self._servers: list[threading.Thread] = []
        self.clock_s = 0.0
        # The welding power source, wired to the cell's I/O (the same wiring file the gateway sends).
        self.wiring = wiring or load_wiring()
        self.power = PowerSource(power_faults, ignition_time_s)
        self.ipo_step_s = float(ipo_step_s)
        # A slow link (real seconds the gateway's records take to reach the program); with it, a
        # READ that has to wait costs controller time: the arm stands still meanwhile.
        if not 0.0 <= float(link_delay_s) <= 10.0:
            raise SimControllerError(f"link delay must be 0 to 10 s, got {link_delay_s!r}")
        self.link_delay_s = float(link_delay_s)
        self.read_waits: list[dict] = []    # READs that waited for the link: when (clock), how long
        self.stops: list[dict] = []         # moves cut short by a CANCEL from a condition: where and when
        self._cancel = False
        self._hold_pending = False
        self._clock_owner: int | None = None
        self._arc_seen = ("off", False)
        self.io_log: list[dict] = []        # time, signal, value of every output written
        self.paused: list[str] = []         # run-time errors that stopped a program
        # Plan moves where a motion alarm trips once (a collision detection, a drive fault): the
        # motion task pauses with its link open and says nothing more, as a real controller's does.
        self._motion_alarms = {int(seq) for seq in motion_alarm_moves}
        self._load_state()
        self._sources = resident_sources(controller)
        self.ftp_port = self.tcp_port = 0
        self._next_seq = self.last_executed + 1

    # ---- events and state -------------------------------------------------------------
    def add_listener(self, callback) -> None:
        self._listeners.append(callback)

    def _emit(self, event: str, **fields) -> None:
        message = {"event": event, **fields}
        for listener in list(self._listeners):
            try:
                listener(message)
            except Exception:   # a listener's bug must not stop the arm mid-plan
                log.exception("event listener failed on %s", message)

    def _load_state(self) -> None:
        path = self.root / STATE_FILE
        state = json.loads(path.read_text()) if path.exists() else {}
        self.saved = state.get("saved", {})
        lib = self.saved.get("pbd_lib", {})
        self.plan_tag = lib.get("vi_plan_tag")
        self.last_executed = int(lib.get("vi_last_done", 0))
        self.position_mm = list(state.get("position_mm", self.limits.home_mm))
        self.orientation_zyz_deg = state.get("orientation_zyz_deg", state.get("orientation_zyz"))  # the old name too
        self.joints_deg = state.get("joints_deg")

    def _save_state(self) -> None:
        with self._state_lock:
            state = {"saved": self.saved, "position_mm": self.position_mm, "orientation_zyz_deg": self.orientation_zyz_deg,
                     "joints_deg": self.joints_deg}
            temporary = self.root / (STATE_FILE + ".tmp")
            temporary.write_text(json.dumps(state))
            os.replace(temporary, self.root / STATE_FILE)

    def saved_variable(self, program: str, name: str, value) -> None:
        self.saved.setdefault(program, {})[name] = value
        if program == "pbd_lib" and name == "vi_last_done":
            self.last_executed = int(value)
        if program == "pbd_lib" and name == "vi_plan_tag":
            self.plan_tag = int(value)
        self._save_state()

    # ---- life cycle -------------------------------------------------------------------
    def start(self) -> "SimController":
        ftp_port, tcp_port = self._requested_ports
        try:
            self._tcp = socket.create_server((self.host, tcp_port), reuse_port=False)
        except OSError as error:
            raise SimControllerError(f"cannot listen on TCP {self.host}:{tcp_port}: {error}") from None
        self._tcp.settimeout(0.1)
        self.tcp_port = self._tcp.getsockname()[1]
        folder = self.root / PLAN_FOLDER
        folder.mkdir(exist_ok=True)
        authorizer = DummyAuthorizer()
        authorizer.add_user(*self._ftp_credentials, str(folder), perm="elradfmw")
        handler = type("ControllerFTP", (FTPHandler,), {"authorizer": authorizer,
                                                        "banner": f"pbdcell simulated {self.kind.upper()}"})
        try:
            self._ftp = FTPServer((self.host, ftp_port), handler, ioloop=IOLoop())
        except OSError as error:
            self._tcp.close()
            raise SimControllerError(f"cannot listen on FTP {self.host}:{ftp_port}: {error}") from None
        self.ftp_port = self._ftp.address[1]
        self.interpreter = self._load_programs()
        thread = threading.Thread(target=self._serve_ftp, daemon=True, name="sim-robot-ftp")
        thread.start()
        self._servers.append(thread)
        self._emit("started", ftp_port=self.ftp_port, tcp_port=self.tcp_port)
        modes = {"both": ("PBD_SOCK", "PBD_FILE"), "socket": ("PBD_SOCK",), "ftp": ("PBD_FILE",)}[self.transport]
        for name in modes:
            self._servers.append(self.interpreter.activate(name))
        return self

    def run_standalone(self, text: str) -> str | None:
        """Load a standalone program beside the resident ones (an emitted one) and run it in this
        thread, as the controller's motion task; the error that paused it, or None when it ended."""
        tree = parse(text)
        self.interpreter.load(tree)
        error = self.interpreter.run(tree.name)
        return None if error is None else str(error)

    def _load_programs(self) -> Interpreter:
        interpreter = Interpreter(self)
        trees = []
        for file_name, text in self._sources.items():
            if file_name == "pbd_sock.pdl" and self.transport == "ftp":
                continue
            if file_name == "pbd_file.pdl" and self.transport == "socket":
                continue
            try:
                trees.append(parse(text))
            except PbdError as error:
                raise SimControllerError(f"{file_name}: {error}") from None
        try:
            interpreter.load(*trees, saved=self.saved)
        except PbdError as error:
            raise SimControllerError(str(error)) from None
        # What the installer sets on the teach pendant (saved variables, docs/pdl2.md).
        interpreter.set_variable("pbd_lib", "vi_torch_dout", self.torch_output)
        interpreter.set_variable("pbd_lib", "vi_err_nofile", E_FILE_MISSING)
        if self.transport != "socket":
            interpreter.set_variable("pbd_file", "vs_plan_name", self.plan_name)
        return interpreter

    def stop(self) -> None:
        """Close both servers and drop any connection (like a controller power-off)."""
        self._stopping.set()
        for thread in list(self._servers):
            thread.join(timeout=5)
        self._servers.clear()
        for handle in list(getattr(self, "interpreter", Interpreter()).luns.values()):
            try:
                handle.close()
            except OSError:
                pass
        self._tcp.close()
        self._emit("stopped")

    def __enter__(self) -> "SimController":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _serve_ftp(self) -> None:
        try:
            while not self._stopping.is_set():
                self._ftp.ioloop.loop(timeout=0.05, blocking=False)
        finally:
            self._ftp.close_all()

    # ---- ControllerPort: clock, devices -----------------------------------------------
    def now_s(self) -> float:
        return self.clock_s

    def poll(self) -> None:
        if self._stopping.is_set():
            raise Shutdown()
        self._fire_hold()
        if self._held.is_set() and self._in_hold_program():
            self._wait_while_held()

    def _fire_hold(self) -> None:
        """The HOLD event reaches the programs' enabled HOLD conditions at once (their task's next
        statement or interpolation step: the clock of the model), e.g. arc off."""
        if self._hold_pending and self._clock_owner in (None, threading.get_ident()):
            self._hold_pending = False
            interpreter = getattr(self, "interpreter", None)
            if interpreter is not None:
                interpreter.fire("HOLD")

    # HOLD (the pendant's HOLD button) suspends HOLD programs and their motion at the next
    # statement or move boundary; START (`release_hold`) resumes them (pdl2.md section 1.6).
    def hold(self) -> None:
        self._held.set()
        self._hold_pending = True
        self._emit("hold", pressed=True)

    def release_hold(self) -> None:
        self._held.clear()
        self._emit("hold", pressed=False)

    def _in_hold_program(self) -> bool:
        task = getattr(getattr(self, "interpreter", None), "_local", None)
        task = getattr(task, "task", None)
        return task is not None and not task.program.tree.nohold

    def _wait_while_held(self) -> None:
        while self._held.is_set():
            if self._stopping.wait(0.02):
                raise Shutdown()

    def delay(self, ms: int) -> None:
        # One clock for the arm: only the task that runs the plan (the last to move or to switch
        # an output) advances it; the other mode program's idle polling does not.
        if self._clock_owner in (None, threading.get_ident()):
            self.clock_s += ms / 1000.0
            self.power.update(self.clock_s, self.position_mm)
        if self._stopping.wait(max(DELAY_FLOOR_S, ms / 1000.0 * self.time_scale)):
            raise Shutdown()

    def _read_waited(self, real_s: float) -> None:
        """A READ waited `real_s` for the slow link: the program stood still, and so did the arm (its
        move has ended: the model runs each move to its end before the program goes on). The clock
        runs at the simulation's speed (1 / time_scale; real time when time_scale is 0)."""
        if self._clock_owner not in (None, threading.get_ident()):
            return
        waited_s = real_s / self.time_scale if self.time_scale > 0 else real_s
        self.read_waits.append({"t_s": self.clock_s, "waited_s": waited_s, "position_mm": list(self.position_mm),
                                "arc": self.power.state})
        self.clock_s += waited_s
        self.power.update(self.clock_s, self.position_mm)

    def _ud_path(self, path: str) -> Path:
        if not path.upper().startswith("UD:"):
            raise PdlRuntimeError(E_LUN, f"device of {path!r} is not simulated (only UD: and NETT:)")
        parts = [p for p in path[3:].replace("/", "\\").split("\\") if p]
        if any(p in (".", "..") for p in parts):
            raise PdlRuntimeError(E_LUN, f"bad path {path!r}")
        return self.root.joinpath(*parts)

    def open(self, path: str, mode: str, options: dict):
        if path.upper() == "NETT:":
            return _SocketLun(self)
        if mode not in ("r", "w", "a", "rw"):
            raise PdlRuntimeError(E_LUN, f"OPEN FILE mode {mode!r}")
        return _FileLun(self, self._ud_path(path), "r" if mode == "r" else mode[0])

    def dv_cntrl(self, handle, code: int, args: list, variant: str = "DV_CNTRL") -> int:
        if not isinstance(handle, _SocketLun):
            raise PdlRuntimeError(E_LUN, f"{variant}({code}) needs a NETT: LUN")
        if variant == "DV4_CNTRL" and self.kind != "c4g" or variant == "DV_CNTRL" and self.kind != "c5g":
            raise PdlRuntimeError(E_LUN, f"{variant} does not exist on a {self.kind.upper()}")
        if code == 28:
            return 0                                   # TCP options (keep-alive): nothing to simulate
        if code == 29:
            handle.accept()
            return 0
        if code == 31:
            handle.disconnect()
            return 0
        raise PdlRuntimeError(E_LUN, f"{variant}({code}) is not simulated")

    def _accept(self) -> socket.socket:
        while True:
            self.poll()
            try:
                connection, peer = self._tcp.accept()
            except socket.timeout:
                continue
            except OSError:
                raise Shutdown() from None
            connection.settimeout(0.1)
            # The controller sends each record at once (no Nagle): the program writes ACK and GATE back
            # to back and waits for GO; with Nagle the GATE would wait for the gateway's delayed ACK
            # (~40 ms a move). Whether a real controller's NETT: does the same is open (docs/pdl2.md).
            connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._new_run = True
            self._emit("connected", peer=f"{peer[0]}:{peer[1]}")
            return connection

    def sys_call(self, command: str, args: list) -> None:
        if command == "FD" and len(args) == 1 and isinstance(args[0], str):
            try:
                self._ud_path(args[0]).unlink()
            except FileNotFoundError:
                raise PdlRuntimeError(E_FILE_MISSING, f"SYS_CALL('FD'): {args[0]} does not exist") from None
            return
        raise PdlRuntimeError(E_LUN, f"SYS_CALL({command!r}) is not simulated")

    def output(self, array: str, index: int, value) -> None:
        self._clock_owner = threading.get_ident()
        before = self._outputs.get((array, index), False)
        self._outputs[(array, index)] = value
        self.io_log.append({"t_s": self.clock_s, "signal": f"${array}[{index}]",
                            "value": value if array == "AOUT" else bool(value)})
        if array == "DOUT" and bool(value) != bool(before):
            self._drive_power_source(index, bool(value))

    def _drive_power_source(self, index: int, on: bool) -> None:
        """The outputs wired to the power source (pure model) switch it, at the model's time and place."""
        wiring, tcp = self.wiring, self.position_mm
        if index == wiring.gas_dout:
            self.power.gas(on, self.clock_s, tcp)
        if index == wiring.arc_dout:
            if on:
                self.power.select(self._group(wiring.seam_dout, wiring.seam_bits), self.selected_schedule())
            self.power.arc_on(on, self.clock_s, tcp)

        self._arc_watch()

    def _arc_watch(self) -> None:
        """An "arc" event on every change of the power source's state or gas."""
        now = (self.power.state, self.power.gas_on)
        if now != self._arc_seen:
            self._arc_seen = now
            self._emit("arc", state=now[0], gas_on=now[1], seam=self.power.seam, t_s=self.clock_s,
                       position_mm=[float(v) for v in self.position_mm])

    def _group(self, first: int, bits: int) -> int:
        return sum(1 << i for i in range(bits) if self._outputs.get(("DOUT", first + i), False))

    def selected_schedule(self) -> dict:
        """What the outputs tell the source: the job number (binary group) and the analog values."""
        wiring, out = self.wiring, {}
        if wiring.job_bits:
            out["job"] = self._group(wiring.job_dout, wiring.job_bits)
        if wiring.wfs_aout:
            out["wire_feed_mm_min"] = int(self._outputs.get(("AOUT", wiring.wfs_aout), 0))
        if wiring.volts_aout:
            out["voltage_mv"] = int(self._outputs.get(("AOUT", wiring.volts_aout), 0))
        return out

    def input(self, array: str, index: int):
        if array == "DIN" and index == self.wiring.arc_ok_din:
            self.power.update(self.clock_s, self.position_mm)
            self._arc_watch()
            return self.power.arc_established
        return self._outputs.get((array, index), False)

    def arm_position(self):
        zyz = self.orientation_zyz_deg or [0.0, 0.0, 0.0]
        return Position(*(float(v) for v in self.position_mm), *(float(v) for v in zyz), "")

    def weld_report(self) -> dict:
        """The weld made (the power source's beads, ignitions, events) and where motion was cut."""
        return {"units": {"points": "mm (user frame)", "t": "s (controller clock)"},
                "beads": self.power.weld_made(),
                "ignitions": [{"seam": i.seam, "t_s": i.t_s, "established": i.established}
                              for i in self.power.ignitions],
                "events": [{"t_s": t, "what": what} for t, what in self.power.events],
                "stops": list(self.stops)}

    @property
    def torch_on(self) -> bool:
        """The pen / torch output of a version 1 plan, or the arc-on output of the welding wiring."""
        return bool(self._outputs.get(("DOUT", self.torch_output), False)
                    or self._outputs.get(("DOUT", self.wiring.arc_dout), False))

    def task_ended(self, program: str, error) -> None:
        if error is not None:
            # An alarm holds the arm: the HOLD conditions run (the torch output drops at once).
            self._hold_pending = True
            self._fire_hold()
            self.paused.append(str(error))
            log.error("program %s paused: %s", program, error)
            self._emit("paused", program=program, reason=str(error))

    # ---- what the programs write ------------------------------------------------------
    def _record_written(self, record, mode: str) -> None:
        if isinstance(record, records.Ready):
            self._next_seq = record.last_executed + 1
            self._emit("program_loaded", mode=mode, resume_after=record.last_executed, plan_tag=record.plan_tag)
        elif isinstance(record, records.Progress):
            self._next_seq = record.seq + 1
            self._emit("executed", mode=mode, seq=record.seq)
        elif isinstance(record, records.Done):
            self._emit("done", mode=mode, count=record.count)
        elif isinstance(record, records.Halted):
            self._new_run = True
            self._emit("halted", mode=mode, reason=record.reason, last_executed=record.last_executed)
        elif isinstance(record, records.Error):
            self._new_run = True
            self._emit("error", mode=mode, seq=record.seq, reason=record.reason)

    # ---- motion -----------------------------------------------------------------------
    def pos_in_range(self, position) -> bool:
        if isinstance(position, JointPos):
            return False
        try:
            self._cell.joints_for(position.xyz, position.zyz, self._start_joints(position.zyz))
        except KinematicsError:
            return False
        return True

    def _start_joints(self, zyz):
        if self.joints_deg is not None:
            return np.asarray(self.joints_deg)
        return self._cell.joints_for(self.position_mm, self.orientation_zyz_deg or zyz)

    def motion_control(self, word: str, detail: str) -> None:
        if word == "CANCEL":
            self._new_run = True       # nothing queued survives; the next move starts a new path
            self._cancel = True        # from a condition during a move: the move stops at this step
        elif word in ("HOLD", "PAUSE"):
            raise PdlRuntimeError(E_MOTION, f"{word} is not simulated")

    def move(self, request: MoveRequest) -> None:
        move, element, end_joints, duration = plan_move(self._cell, self.limits, self.position_mm,
                                                        self.orientation_zyz_deg, self.joints_deg, request,
                                                        self._next_seq)
        to, zyz = move["to_mm"], move["orientation_zyz_deg"]
        self._clock_owner = threading.get_ident()
        self._wait_while_held()
        if move["seq"] in self._motion_alarms:
            self._motion_alarms.discard(move["seq"])
            raise PdlRuntimeError(E_MOTION, f"motion alarm at move {move['seq']} (simulated: a collision "
                                            f"detection or a drive fault)")
        self._emit("executing", seq=move["seq"])
        self._cancel = False
        for action in request.on_start:
            action()
        move["process"] = self.torch_on
        if request.weave_type:
            move["weave"] = {"type": request.weave_type, "table": request.weave_num}
        if request.on_port or self.power.state in ("burning", "igniting") or self._hold_pending:
            cut = self._interpolate(element, move, request, duration)
            if cut is not None:
                move, element, end_joints, duration = cut
                to = move["to_mm"]
        wait = max(self.min_move_s, duration * self.time_scale)
        if wait > 0 and self._stopping.wait(wait):
            raise Shutdown()
        # When it ran on the controller clock, and whether it was blended into the next (no stop).
        move.update(t_start_s=self.clock_s, t_end_s=self.clock_s + duration, fly=bool(request.fly and request.advance))
        with self._trace_lock:
            if not move.get("empty"):
                if self._new_run or not self._runs:
                    self._runs.append({"start": list(self.position_mm), "moves": [], "elements": [],
                                       "t0": self.clock_s})
                    self._new_run = False
                self._runs[-1]["moves"].append(move)
                self._runs[-1]["elements"].append(element)
        self.clock_s += duration
        self.position_mm, self.orientation_zyz_deg = list(to), list(zyz)
        self.joints_deg = [float(q) for q in end_joints]
        self._save_state()
        self.power.update(self.clock_s, self.position_mm)
        if move.get("cut"):
            return             # a cancelled move never reaches its end: no AT END actions
        for action in request.on_end:
            action()

    def _interpolate(self, element, move: dict, request: MoveRequest, duration: float):
        """Run the move at the interpolation step: the power source follows the torch, the ports of
        the move's conditions are scanned every step, and a CANCEL from their actions (or a HOLD
        condition) stops the arm at that step. Returns the cut move (move, element, joints,
        duration), or None when the move ran to its end."""
        steps = max(1, int(np.ceil(duration / self.ipo_step_s)))
        s = np.minimum(np.arange(1, steps + 1) * self.ipo_step_s * move["speed_mm_s"], element.length)
        points = element.points_at(s)
        ports = [(array, index, edge, action, bool(self.input(array, index)))
                 for array, index, edge, action in request.on_port]
        t0, start = self.clock_s, list(self.position_mm)
        for k in range(steps):
            t = t0 + min((k + 1) * self.ipo_step_s, duration)
            self.clock_s, self.position_mm = t, [float(v) for v in points[k]]
            self.power.update(t, self.position_mm)
            self._arc_watch()
            self._fire_hold()
            for i, (array, index, edge, action, before) in enumerate(ports):
                now = bool(self.input(array, index))
                if now != before and (now if edge == "RISE" else not now):
                    action()
                ports[i] = (array, index, edge, action, now)
            if self._cancel:
                break
        self.clock_s, self.position_mm = t0, start
        if not self._cancel or k == steps - 1:
            return None
        return self._cut(element, move, float(s[k]), points[k], t - t0)

    def _cut(self, element, move: dict, s_mm: float, stop_mm, elapsed_s: float):
        """The move as far as it went: a linear move to the stop point, or the same arc (through a via
        point on the travelled part) to it."""
        stop = [float(v) for v in stop_mm]
        cut = dict(move, to_mm=stop, blend_mm=0.0, cut=True)
        if move["type"] == "circular":
            cut["via_mm"] = [float(v) for v in element.points_at(np.array([s_mm / 2]))[0]]
        self.stops.append({"seq": move["seq"], "t_s": self.clock_s + elapsed_s, "position_mm": stop,
                           "travelled_mm": s_mm})
        start_joints = self._start_joints(move["orientation_zyz_deg"])
        end_joints = self._cell.joints_for(stop, move["orientation_zyz_deg"], start_joints)
        if s_mm < 1e-3:
            cut["empty"] = True            # stopped where it started: nothing to trace
            return cut, element, end_joints, elapsed_s
        if move["type"] == "joint":
            return cut, JointPath(self._cell, start_joints, end_joints), end_joints, elapsed_s
        try:
            (new_element,) = motion.move_elements(self.position_mm, [cut])
        except motion.MotionError:         # an arc cut too short to have a via point apart
            cut["type"] = "linear"
            cut.pop("via_mm", None)
            (new_element,) = motion.move_elements(self.position_mm, [cut])
        return cut, new_element, end_joints, elapsed_s

    # ---- traces -----------------------------------------------------------------------
    def executed_moves(self) -> list[dict]:
        """Every move executed so far (cut ones as far as they went), in order, with their times."""
        with self._trace_lock:
            return [dict(move) for run in self._runs for move in run["moves"]]

    def last_move(self) -> dict | None:
        with self._trace_lock:
            return dict(self._runs[-1]["moves"][-1]) if self._runs and self._runs[-1]["moves"] else None

    def status(self) -> dict:
        return {"plan_tag": self.plan_tag, "last_executed": self.last_executed,
                "position_mm": list(self.position_mm), "orientation_zyz_deg": self.orientation_zyz_deg,
                "joints_deg": self.joints_deg, "ftp_port": self.ftp_port, "tcp_port": self.tcp_port,
                "torch_on": self.torch_on}

    def trace(self, dt_s: float = 0.01) -> dict:
        """Tool-centre path of everything executed (user frame, mm) and where the torch was on:
        where the real arm and pen put it when the controller runs on a cell profile with robot errors."""
        with self._trace_lock:
            runs = [{key: (list(value) if isinstance(value, list) else value) for key, value in run.items()}
                    for run in self._runs]
        return trace_of_runs(runs, dt_s, self.cell_profile)

    def pen_trace(self, dt_s: float = 0.01) -> np.ndarray:
        trace = self.trace(dt_s)
        return trace["p_mm"][trace["process"]]

    def write_trace(self, path: str | Path, dt_s: float = 0.01) -> None:
        """The trace as CSV (t_s,x_mm,y_mm,z_mm,process,seq) or JSON (by extension)."""
        write_trace(self.trace(dt_s), path)


def plan_move(cell: CellKinematics, limits: safety.Limits, position_mm, orientation_zyz_deg, joints_deg,
              request: MoveRequest, seq: int):
    """One MOVE on the NS-16 model (pure): (move dict, path element, end joints, duration s).

    PdlRuntimeError(E_MOTION) when the target or the path is out of reach: on a controller
    that is a motion error, which pauses the program.
    """
    if isinstance(request.target, JointPos):
        raise PdlRuntimeError(E_MOTION, "MOVE TO a JOINTPOS is not simulated", request.line)
    to, zyz = request.target.xyz, request.target.zyz
    # The speed override ($PROG_SPD_OVR, set at pbd_net's gate) scales the programmed speed.
    override = min(max(float(request.override_percent), 0.0), 100.0)
    # The move in the plan's (format 3) names, with the controller's own POS angles beside the
    # quaternion the cell's checks read.
    move = {"type": request.kind.lower(), "to_mm": to, "orientation_zyz_deg": zyz, QUAT: quat_from_zyz(zyz),
            "speed_mm_s": request.lin_spd_m_s * 1000.0 * override / 100.0, "override_percent": override, "seq": seq,
            "blend_mm": request.fly_dist_mm if request.fly and request.advance else 0.0}
    if request.via is not None:
        move["via_mm"] = request.via.xyz
    if not move["speed_mm_s"] > 0:
        raise PdlRuntimeError(E_MOTION, "$LIN_SPD must be positive", request.line)
    start_zyz = orientation_zyz_deg or zyz
    try:
        start_joints = (np.asarray(joints_deg) if joints_deg is not None
                        else cell.joints_for(position_mm, start_zyz))
        end_joints = cell.joints_for(to, zyz, start_joints)
    except KinematicsError as error:
        raise PdlRuntimeError(E_MOTION, f"target {to} mm out of reach: {error}", request.line) from None
    if move["type"] == "joint":
        element = JointPath(cell, start_joints, end_joints)
    else:
        refusal = safety.reach_refusal(0, position_mm, quat_from_zyz(start_zyz), move, limits, ComauArm(limits))
        if refusal is not None:
            raise PdlRuntimeError(E_MOTION, f"path out of reach: {refusal.reason}", request.line)
        try:
            (element,) = motion.move_elements(position_mm, [move])
        except motion.MotionError as error:
            raise PdlRuntimeError(E_MOTION, str(error), request.line) from None
    duration = motion.duration_s(motion.segments(position_mm, [move], [element]))
    return move, element, end_joints, duration


def trace_of_runs(runs: list[dict], dt_s: float = 0.01, cell_profile=None) -> dict:
    """The sampled path of every run, one after the other; with a cell profile each run goes
    through the real arm's errors (`robot.executed`, the qualification's code path too), the
    run's index its seed."""
    pieces, t0 = [], 0.0
    for index, run in enumerate(runs):
        samples = executed_samples(run["start"], run["moves"], run["elements"], dt_s=dt_s, t0_s=t0,
                                   profile=cell_profile, run_seed=index)
        samples["seq"] = np.array([run["moves"][i]["seq"] for i in samples["move_index"]], dtype=int)
        pieces.append(samples)
        t0 += motion.duration_s(motion.segments(run["start"], run["moves"], run["elements"]))
    if not pieces:
        return {"t_s": np.zeros(0), "p_mm": np.zeros((0, 3)), "process": np.zeros(0, bool), "seq": np.zeros(0, int)}
    return {key: np.concatenate([p[key] for p in pieces]) for key in ("t_s", "p_mm", "process", "seq")}


def write_trace(trace: dict, path: str | Path) -> None:
    path = Path(path)
    rows = zip(trace["t_s"], trace["p_mm"], trace["process"], trace["seq"])
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps({"units": {"t": "s", "p": "mm (user frame)"},
                                    "t_s": trace["t_s"].tolist(), "p_mm": trace["p_mm"].tolist(),
                                    "process": trace["process"].tolist(), "seq": trace["seq"].tolist()}))
        return
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t_s", "x_mm", "y_mm", "z_mm", "process", "seq"])
        for t, p, on, seq in rows:
            writer.writerow([f"{t:.4f}", f"{p[0]:.4f}", f"{p[1]:.4f}", f"{p[2]:.4f}", int(on), int(seq)])


def main(argv: list[str]) -> int:
    from pbdcell.bus.config import positive_argument as positive_float_argument
    from pbdcell.bus.config import port_or_zero_argument, speed_factor_argument

    parser = argparse.ArgumentParser(prog="pbdcell sim-robot", description=__doc__.split("\n\n")[0],
                                     epilog="--robot-backend comau-pdl2 (the default) picks this simulator "
                                            "(pbdcell.robot.sim_robot, docs/robot-backends.md)")
    parser.add_argument("--controller", choices=("c5g", "c4g"), default="c5g", help="which pbd_net to run")
    parser.add_argument("--transport", choices=("both", "socket", "ftp"), default="both",
                        help="activate pbd_sock, pbd_file or both (a real cell activates one)")
    parser.add_argument("--ftp-port", type=port_or_zero_argument, default=2121, help="0: any free port")
    parser.add_argument("--tcp-port", type=port_or_zero_argument, default=5151, help="0: any free port")
    parser.add_argument("--root", default=None, help="the controller's UD: directory (default: a temporary one)")
    parser.add_argument("--plan-name", default=DEFAULT_PLAN_NAME, help="pbd_file's plan file name (vs_plan_name)")
    parser.add_argument("--torch-output", type=int, default=DEFAULT_TORCH_OUTPUT,
                        help="$DOUT index of the torch (pbd_lib's vi_torch_dout)")
    parser.add_argument("--trace-out", default=None, help="write the trace here on exit (.csv or .json)")
    parser.add_argument("--cell-profile", choices=("ideal", "paper"), default="ideal",
                        help="the simulated cell's error profile: paper puts the real arm's errors (repeatability, "
                             "accuracy, taught user frame, TCP, corner lag, pen) on the pen trace; ideal: exact "
                             "(docs/simulation.md)")
    parser.add_argument("--time-scale", type=speed_factor_argument, default=1.0,
                        help="1 = real time, 0 = as fast as possible")
    parser.add_argument("--link-delay-s", type=float, default=0.0,
                        help="a slow link: the gateway's records reach the program this many real seconds late, "
                             "and a READ that waits for one costs controller time (the arm stands still); "
                             "0 to 10, default 0 (docs/pdl2.md)")
    parser.add_argument("--motion-alarm-at-move", type=int, action="append", default=[], metavar="SEQ",
                        help="a motion alarm trips at plan move SEQ, once: the program pauses there and says "
                             "nothing more (a collision detection, a drive fault); repeatable")
    parser.add_argument("--bind", default=HOST, help="address to listen on (0.0.0.0 in a container)")
    parser.add_argument("--ftp-user", default=FTP_USER)
    parser.add_argument("--ftp-password-file", help="file holding the FTP password (default password: pbd)")
    parser.add_argument("--no-bus", action="store_true", help="do not publish the tool path and pen trace on the bus")
    weld = parser.add_argument_group("the simulated power source (docs/welding.md)")
    weld.add_argument("--weld-wiring", default="", help="the cell's welding wiring file (default: the shipped one, "
                                                        "as the gateway's weld_wiring_file)")
    weld.add_argument("--ignition-time-s", type=positive_float_argument, default=0.1,
                      help="time from arc on to arc established")
    weld.add_argument("--fail-ignition", action="append", default=[], metavar="SEAM:COUNT",
                      help="the first COUNT ignitions on seam SEAM fail (COUNT 'all': never ignites); repeatable")
    weld.add_argument("--lose-arc", action="append", default=[], metavar="SEAM@MM|SEAM@Ts",
                      help="lose the arc on seam SEAM after MM of arc-on travel, or at controller time T s; repeatable")
    weld.add_argument("--weld-scenario", default=None,
                      help="a JSON file of power source faults: {\"fail_ignition\": [\"2:1\"], \"lose_arc\": [\"1@40\"], "
                           "\"ignition_time_s\": 0.1} (added to the options)")
    weld.add_argument("--weld-out", default=None, help="write the weld made (JSON) here on exit")
    args = parser.parse_args(argv)
    from pbdcell.simulation.realcell import cell_profile

    logging.basicConfig(level=logging.INFO, format="%(asctime)s sim-robot %(message)s")
    logging.getLogger("pyftpdlib").setLevel(logging.WARNING)
    root = args.root or tempfile.mkdtemp(prefix="pbdcell-ud-")
    try:
        password = (Path(args.ftp_password_file).read_text(encoding="utf-8").strip() if args.ftp_password_file
                    else FTP_PASSWORD)
    except (OSError, UnicodeDecodeError) as error:
        print(f"pbdcell sim-robot: --ftp-password-file {args.ftp_password_file}: "
              f"{getattr(error, 'strerror', None) or error}", file=sys.stderr)
        return 2
    try:
        wiring = load_wiring(args.weld_wiring)
        faults, ignition_time_s = weld_faults(args.fail_ignition, args.lose_arc, args.weld_scenario,
                                              args.ignition_time_s)
    except PbdError as error:
        print(f"pbdcell sim-robot: {error}", file=sys.stderr)
        return 2
    try:
        controller = SimController(root, args.ftp_port, args.tcp_port, time_scale=args.time_scale,
                                   on_event=lambda message: log.info("%s", json.dumps(message)),
                                   host=args.bind, ftp_user=args.ftp_user, ftp_password=password,
                                   controller=args.controller, transport=args.transport,
                                   plan_name=args.plan_name, torch_output=args.torch_output, wiring=wiring,
                                   power_faults=faults, ignition_time_s=ignition_time_s,
                                   cell_profile=cell_profile(args.cell_profile), link_delay_s=args.link_delay_s,
                                   motion_alarm_moves=args.motion_alarm_at_move)
    except OSError as error:
        print(f"pbdcell sim-robot: --root {root}: {error.strerror or error}", file=sys.stderr)
        return 2
    except (PbdError, ValueError) as error:
        print(f"pbdcell sim-robot: {error}", file=sys.stderr)
        return 2
    from pbdcell.bus import signals

    done = threading.Event()
    signals.install()  # lock-free handlers (a burst deadlocked Event.set in a handler); a thread sets `done`
    signals.notify(done)
    try:
        controller.start()
    except SimControllerError as error:
        print(f"pbdcell sim-robot: {error}", file=sys.stderr)
        return 1
    print(f"sim-robot: FTP {args.bind}:{controller.ftp_port} (user {args.ftp_user}), TCP {args.bind}:{controller.tcp_port}, "
          f"root {root}, {args.controller.upper()} running pdl2/ ({args.transport})", flush=True)
    if args.no_bus:
        done.wait()
    else:
        from pbdcell.bus.config import load_bus_config
        from pbdcell.bus.service import running
        from pbdcell.robot.sim_robot_bus import SimRobotBus

        with running("sim-robot", load_bus_config()) as svc:
            SimRobotBus(svc, controller)
            svc.ready()
            while not done.wait(0.2) and not svc.stop.is_set():
                pass
    controller.stop()
    if args.trace_out:
        controller.write_trace(args.trace_out)
        print(f"sim-robot: trace written to {args.trace_out}", flush=True)
    if args.weld_out:
        Path(args.weld_out).write_text(json.dumps(controller.weld_report()))
        print(f"sim-robot: weld made written to {args.weld_out}", flush=True)
    return 0


def weld_faults(fail_ignition: list, lose_arc: list, scenario_path: str | None, ignition_time_s: float):
    """The power source's faults from the options and a scenario file; PbdError (named) if bad."""
    from pbdcell.simulation.power_source import PowerSourceError
    if scenario_path:
        try:
            scenario = json.loads(Path(scenario_path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
            raise PowerSourceError(f"--weld-scenario {scenario_path}: cannot read it: "
                                   f"{getattr(error, 'strerror', None) or error}") from None
        unknown = set(scenario) - {"fail_ignition", "lose_arc", "ignition_time_s"} if isinstance(scenario, dict) else None
        if unknown is None or unknown:
            raise PowerSourceError(f"--weld-scenario {scenario_path}: an object with fail_ignition, lose_arc, "
                                   f"ignition_time_s (unknown: {sorted(unknown or [])})")
        lists = [scenario.get(key, []) for key in ("fail_ignition", "lose_arc")]
        if not all(isinstance(items, list) and all(isinstance(i, str) for i in items) for items in lists):
            raise PowerSourceError(f"--weld-scenario {scenario_path}: fail_ignition and lose_arc are lists of strings")
        fail_ignition, lose_arc = [*fail_ignition, *lists[0]], [*lose_arc, *lists[1]]
        value = scenario.get("ignition_time_s", ignition_time_s)
        if type(value) not in (int, float) or not 0 < value < 60:
            raise PowerSourceError(f"--weld-scenario {scenario_path}: ignition_time_s must be 0 < t < 60 s")
        ignition_time_s = float(value)
    return PowerSourceFaults.parse(fail_ignition, lose_arc), ignition_time_s

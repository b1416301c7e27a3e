"""TCP streaming of plan records to the controller, for the gateway.

Drives `stream_protocol.StreamSender` over a socket: connects (and reconnects after a
dropped link or a controller restart, resuming where the controller says it is),
sends moves only while the interlock permits motion, and sends STOP as soon as it does
not. Progress goes to `on_event` as dicts: connected, program_loaded, waiting,
executing (k of n executed), arc_restart (seq, restarts: an arc loss restarted), stalled (seq,
silent_s, bound_s: the controller owes a report and has been silent for longer than that move
can take: its program is paused on the controller), done, error, halted, disconnected.

A stop sent to a controller that has stalled ends the run after STOP_CONFIRM_S more of silence,
halted and unconfirmed (reason says so): a paused program never answers it, and Stop must end
the run all the same.

After a dropped link the controller has halted; the client reconnects and resumes as
long as the interlock still permits motion (a gateway that wants an operator to re-arm
after a link loss disarms on the `disconnected` event). A stop requested while the link
is down ends the run without reconnecting.
"""
from __future__ import annotations

import select
import socket
import threading
import time

from pbdcell.errors import PbdError
from pbdcell.robot.interlock import Interlock
from pbdcell.robot.move_time import STOP_CONFIRM_S, SilenceWatch, silence_bounds_s
from pbdcell.robot.stream_protocol import (AtGate, Executed, Finished, ProtocolViolation, Refused, Restarted,
                                           Resumed, Stopped, StreamSender)


class StreamError(PbdError):
    """The controller could not be reached again, or the run ended without a final report."""


class StreamClient:
    def __init__(self, host: str, port: int, record_list: list, interlock: Interlock, on_event=None,
                 window: int = 8, reconnect_delay_s: float = 0.2, give_up_after_s: float = 30.0,
                 step_mode: bool = False, override_percent: int = 100, go_ahead: bool = True):
        self.host, self.port = host, port
        self.sender = StreamSender(record_list, window, step_mode=step_mode, override_percent=override_percent,
                                   go_ahead=go_ahead)
        # Step and override come from command threads; the run's thread hands them to the sender.
        self._pending_lock = threading.Lock()
        self._pending_step, self._pending_override = False, None
        self.interlock = interlock
        self.on_event = on_event
        self.reconnect_delay_s, self.give_up_after_s = reconnect_delay_s, give_up_after_s
        self.connections = 0
        self.silence_bounds_s = silence_bounds_s(self.sender.moves, self.sender.seams)
        self.stop_confirm_s = STOP_CONFIRM_S

    def step(self) -> None:
        """Single step: release one move (applied by the run's thread within one poll)."""
        if not self.sender.step_mode:
            raise StreamError("the run is not in single step")
        with self._pending_lock:
            self._pending_step = True

    def set_override(self, percent: int) -> None:
        """The speed override from the next move the controller is released for."""
        StreamSender.check_override(percent)
        with self._pending_lock:
            self._pending_override = percent

    def _apply_pending(self) -> None:
        with self._pending_lock:
            step, override = self._pending_step, self._pending_override
            self._pending_step, self._pending_override = False, None
        if override is not None:
            self.sender.set_override(override)
        if step:
            self.sender.step()

    def _emit(self, state: str, **fields) -> None:
        if self.on_event is not None:
            self.on_event({"state": state, "transport": "socket", **fields})

    def _connect(self) -> socket.socket | None:
        """A new connection, or None when a stop is requested meanwhile (the arm is halted already)."""
        deadline = time.monotonic() + self.give_up_after_s
        while True:
            if self.interlock.stop_requested and self.connections:
                return None
            try:
                connection = socket.create_connection((self.host, self.port), timeout=2.0)
                connection.settimeout(5.0)
                self.connections += 1
                self._emit("connected", host=self.host, port=self.port, attempt=self.connections)
                return connection
            except OSError as error:
                if time.monotonic() > deadline:
                    raise StreamError(f"controller at {self.host}:{self.port} unreachable for "
                                      f"{self.give_up_after_s:g} s: {error}") from None
                time.sleep(self.reconnect_delay_s)

    def _handle(self, event) -> None:
        count = self.sender.count
        if isinstance(event, Resumed):
            self._emit("program_loaded", count=count, resume_after=event.last_executed)
        elif isinstance(event, AtGate):
            if self.sender.step_mode:
                self._emit("step_wait", seq=event.seq, count=count)
        elif isinstance(event, Executed):
            self._emit("executing", executed=event.seq, count=count)
        elif isinstance(event, Restarted):
            self._emit("arc_restart", seq=event.seq, restarts=event.restarts)
        elif isinstance(event, Finished):
            self._emit("done", count=count)
        elif isinstance(event, Refused):
            self._emit("error", seq=event.seq, reason=event.reason)
        elif isinstance(event, Stopped):
            self._emit("halted", last_executed=event.last_executed, reason=event.reason)
        elif isinstance(event, ProtocolViolation):
            self._emit("error", seq=self.sender.last_executed + 1, reason=event.reason)

    def run(self) -> str:
        """Stream until the controller reports done, an error, or a halt; returns that state."""
        while self.sender.state not in StreamSender.TERMINAL:
            connection = self._connect()
            if connection is None:
                self.sender.abandon()
                self._emit("halted", last_executed=self.sender.last_executed,
                           reason="stop requested while the link was down")
                break
            try:
                self._session(connection)
            finally:
                connection.close()
            if self.sender.state not in StreamSender.TERMINAL:
                self.sender.connection_lost()
                self._emit("disconnected", last_executed=self.sender.last_executed)
                time.sleep(self.reconnect_delay_s)
        return self.sender.state

    def _watch(self, watch: SilenceWatch) -> None:
        """The silence watchdog, between reads: says once when the controller stalled; after a stop
        to a stalled controller, ends the run unconfirmed (the sender is then halted)."""
        if not self.sender.owes_report and watch.stop_sent_at is None:  # after a STOP its answer is owed, gate or not
            return
        verdict = watch.check(time.monotonic(), self.sender.last_executed, self.sender.override_percent)
        if verdict == "stalled":
            self._emit("stalled", seq=self.sender.last_executed + 1, silent_s=round(watch.silent_s, 1),
                       bound_s=round(watch.bound_s, 1))
        elif verdict == "unconfirmed":
            self.sender.abandon()
            self._emit("halted", last_executed=self.sender.last_executed, confirmed=False,
                       reason=f"stop not confirmed: the controller has sent nothing for {watch.silent_s:.0f} s "
                              f"(its program is paused or hung there); the arm is not known to be at rest, "
                              f"see the teach pendant")

    def _session(self, connection: socket.socket) -> None:
        """One connection; returns when the run ends or the link drops."""
        waiting_said = False
        watch = SilenceWatch(self.silence_bounds_s, time.monotonic(), self.stop_confirm_s)
        outgoing = self.sender.connection_made()
        while self.sender.state not in StreamSender.TERMINAL:
            permitted = self.interlock.motion_permitted
            stop_sent = watch.stop_sent_at is not None
            if not permitted and not stop_sent and self.sender.state == "streaming":
                if self.sender.in_flight or self.interlock.stop_requested:
                    outgoing += self.sender.stop()
                    stop_sent = True
                    watch.stop_sent(time.monotonic())
                elif not waiting_said:
                    self._emit("waiting", reason=self.interlock.why_not())
                    waiting_said = True
            if not stop_sent:
                self._apply_pending()
                outgoing += self.sender.data_to_send(permitted)
            try:
                if outgoing:
                    connection.sendall(outgoing)
                    outgoing = b""
                readable, _, _ = select.select([connection], [], [], 0.05)
                data = connection.recv(65536) if readable else None
            except OSError:
                return
            if data == b"":
                return
            if data:
                watch.heard(time.monotonic())
                for event in self.sender.receive_data(data):
                    self._handle(event)
            else:
                self._watch(watch)

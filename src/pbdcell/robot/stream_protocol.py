"""Socket streaming of plan records, sans I/O: bytes in, events and bytes out.

The gateway's `StreamSender` holds the protocol state; `stream_client` only moves bytes.
The controller's side is the resident PDL2 program (`pdl2/pbd_lib.pdl`, executed by the
simulated controller). The exchange (docs/plan-records.md):

  gateway: HEADER                      controller: READY(last executed of this plan)
  gateway: MOVE last+1 ... (window)    controller: ACK(seq) on queueing, PROGRESS(seq) when executed
  gateway: FOOTER after the last move  controller: DONE(count) when all are executed
  gateway: STOP at any time            controller: HALTED(last executed, reason)
  controller: GATE(seq) before move seq     gateway: GO(seq, override %) or STOP
  controller: RESTART(seq, n) after an arc loss on move seq (version 2), before its PROGRESS

The gate gives the gateway the last word before every move. In a normal run the GO goes
out ahead of time, right behind the move after it (`go_ahead`): the controller reads
MOVE s+1 and then, at the gate of move s, GO s, so the stream is MOVE 1, MOVE 2, GO 1,
MOVE 3, GO 2, ... and the gate's READ finds its GO already received. No gate waits for a
network round trip, so a slow link cannot stop the arm inside a blended seam. The GO
carries the speed override in force when it is sent (`set_override`): a change reaches
the moves whose GO is not out yet. In single step the GO goes only on `step()`, after the
GATE: exactly one move runs per step (the plan is sent without blends, so the arm stops
after each move). A STOP answering a gate halts before that move.

Flow control: at most `window` moves are sent but not yet executed. Resume: on every
new connection the gateway sends the header again and the controller answers with the
last move it executed of that plan (kept across restarts), so the gateway continues
with the next one: no move repeated, none skipped.
"""
from __future__ import annotations

from dataclasses import dataclass

from pbdcell.errors import PbdError
from pbdcell.robot import records
from pbdcell.robot.records import (Ack, Done, Error, Footer, Gate, Go, Halted, Header, Progress, Ready,
                                   RecordError, Restart, Stop)


class StreamProtocolError(PbdError):
    """A call the protocol state does not allow (sending before connecting, ...)."""


class LineSplitter:
    """Reassembles LF-terminated lines from arbitrary chunks of bytes."""

    def __init__(self) -> None:
        self._pending = b""

    def feed(self, data: bytes) -> list[bytes]:
        self._pending += data
        *lines, self._pending = self._pending.split(b"\n")
        if len(self._pending) > 4 * records.MAX_LINE_BYTES:
            raise RecordError("line too long: the peer is not speaking plan records")
        return [line for line in lines if line.strip()]


# Events seen by the gateway.
@dataclass(frozen=True)
class Resumed:
    last_executed: int


@dataclass(frozen=True)
class Accepted:
    seq: int


@dataclass(frozen=True)
class Executed:
    seq: int
    count: int


@dataclass(frozen=True)
class AtGate:
    """The controller waits before move `seq` (answered at once unless single-stepping)."""
    seq: int


@dataclass(frozen=True)
class Restarted:
    """The arc was lost on move `seq` and its seam struck again (`restarts` on that seam)."""
    seq: int
    restarts: int


@dataclass(frozen=True)
class Finished:
    count: int


@dataclass(frozen=True)
class Refused:
    seq: int
    reason: str


@dataclass(frozen=True)
class Stopped:
    last_executed: int
    reason: str


@dataclass(frozen=True)
class ProtocolViolation:
    reason: str


# How far GO ahead may run past the last move the controller reported executed. A STOP is read
# after everything already sent, so this bounds how many released moves still run after a
# STOP (the window alone would allow 8). Three keep the next GOs buffered at the controller
# while the current move runs, even on the slow simulated link of tests/welding (two were
# not enough there), so a blended seam never waits on the link.
GO_AHEAD_MOVES = 3


class StreamSender:
    """Gateway side. States: idle, awaiting_ready, streaming, done, failed, halted."""

    TERMINAL = ("done", "failed", "halted")

    def __init__(self, record_list: list, window: int = 8, step_mode: bool = False, override_percent: int = 100,
                 go_ahead: bool = True):
        header, *moves, footer = record_list
        # Version 2: the seam records (each seam's schedule) follow the header; they are
        # sent again after every READY, since a restarted controller may have lost them.
        # The arc setup record (the cell's wiring) goes with them, first.
        table = (records.Seam, records.ArcSetup)
        self.seams = [r for r in moves if isinstance(r, table)]
        moves = [r for r in moves if not isinstance(r, table)]
        if not isinstance(header, Header) or not isinstance(footer, Footer) or len(moves) != header.count:
            raise StreamProtocolError("records must be a header, the moves, and a footer")
        self._seams_due = False
        if window < 1:
            raise StreamProtocolError(f"window must be at least 1, got {window}")
        self.header, self.moves, self.footer, self.window = header, moves, footer, window
        self.state = "idle"
        self.last_executed = 0
        self.last_acked = 0
        self._next_seq = 1
        self._splitter = LineSplitter()
        self.step_mode = bool(step_mode)
        self.override_percent = _override(override_percent)
        self.gate_seq = 0          # the move the controller waits at, 0 when not waiting
        self._steps = 0            # steps granted and not yet used
        self._released = 0         # the last move a GO released
        # GO ahead of the gate (continuous mode only): False answers each GATE when it comes,
        # a round trip per move (kept to show what the credit prevents, tests/welding).
        self.go_ahead = bool(go_ahead) and not self.step_mode

    @staticmethod
    def check_override(percent) -> int:
        return _override(percent)

    def set_override(self, percent: int) -> None:
        """The speed override for the moves not yet released (GO carries it)."""
        self.override_percent = _override(percent)

    def step(self) -> None:
        """Single step: release the next move (the one waiting at the gate, or the next to arrive)."""
        if not self.step_mode:
            raise StreamProtocolError("not in single step")
        self._steps = 1

    @property
    def count(self) -> int:
        return self.header.count

    @property
    def in_flight(self) -> int:
        """Moves sent on this connection and not yet executed."""
        return max(0, min(self._next_seq - 1, self.count) - self.last_executed) if self.state == "streaming" else 0

    @property
    def owes_report(self) -> bool:
        """Whether the controller owes the next word: its READY, or the report of a move released
        (a move waiting at its gate for a GO not yet given owes nothing)."""
        return self.state == "awaiting_ready" or (self.state == "streaming" and self._released > self.last_executed)

    def connection_made(self) -> bytes:
        if self.state in self.TERMINAL:
            raise StreamProtocolError(f"the run is over ({self.state}); start a new sender")
        self.state, self._splitter = "awaiting_ready", LineSplitter()
        return records.encode(self.header)

    def connection_lost(self) -> None:
        if self.state not in self.TERMINAL:
            self.state = "idle"

    def data_to_send(self, motion_permitted: bool = True) -> bytes:
        """Records the window allows now; none unless streaming and motion is permitted.

        The controller reads one record past the move it runs, then waits at that move's gate
        for GO: GO s must come right after MOVE s+1 (or the FOOTER after the last move) and
        before MOVE s+2. Answering gates, at most two records go beyond the last move
        released; with `go_ahead` each record goes out with the GO of the move before it, as
        far as the window allows (at most `window` moves sent and not executed).
        """
        if self.state != "streaming" or not motion_permitted:
            return b""
        out = []
        if self.gate_seq:
            if self.gate_seq <= self._released:
                self.gate_seq = 0              # its GO went ahead of the gate
            elif not self.step_mode or self._steps:
                out.append(self._go(self.gate_seq))
                self.gate_seq, self._steps = 0, 0
        if self._seams_due:
            out.extend(records.encode(seam) for seam in self.seams)
            self._seams_due = False
        # A GO held back by the horizon: due once the controller has executed far enough.
        pending = self._next_seq - 2
        if self.go_ahead and pending == self._released + 1 and self._may_go_ahead(pending):
            out.append(self._go(pending))
        while True:
            reach = min(self._released + 2, self.last_executed + self.window)
            if self._next_seq <= self.count and self._next_seq <= reach:
                out.append(records.encode(self.moves[self._next_seq - 1]))
            elif self._next_seq == self.count + 1 and self._next_seq <= self._released + 2:
                out.append(records.encode(self.footer))
            else:
                break
            self._next_seq += 1
            # The record after move s is out: GO s may follow it (and must come before the next).
            ahead = self._next_seq - 2
            if self.go_ahead and ahead == self._released + 1 and self._may_go_ahead(ahead):
                out.append(self._go(ahead))
        return b"".join(out)

    def _may_go_ahead(self, seq: int) -> bool:
        return seq <= self.last_executed + GO_AHEAD_MOVES

    def _go(self, seq: int) -> bytes:
        self._released = seq
        return records.encode(Go(seq=seq, override_percent=self.override_percent))

    def stop(self) -> bytes:
        return records.encode(Stop(plan_tag=self.header.plan_tag))

    def abandon(self) -> None:
        """End the run without the controller's word (stopped while the link was down)."""
        if self.state not in self.TERMINAL:
            self.state = "halted"

    def receive_data(self, data: bytes) -> list:
        events = []
        try:
            lines = self._splitter.feed(data)
        except RecordError as error:
            return self._fail(events, str(error))
        for line in lines:
            try:
                record = records.decode(line)
            except RecordError as error:
                return self._fail(events, f"bad record from the controller: {error}")
            events.append(self._handle(record))
            if self.state == "failed":
                break
        return events

    def _fail(self, events: list, reason: str) -> list:
        self.state = "failed"
        events.append(ProtocolViolation(reason))
        return events

    def _handle(self, record):
        if isinstance(record, Ready):
            if record.plan_tag != self.header.plan_tag or not 0 <= record.last_executed <= self.count:
                self.state = "failed"
                return ProtocolViolation(f"controller is ready for plan {record.plan_tag} at "
                                         f"{record.last_executed}, not this plan {self.header.plan_tag}")
            self.last_executed = self.last_acked = record.last_executed
            self._next_seq, self.state = record.last_executed + 1, "streaming"
            self._released, self.gate_seq = record.last_executed, 0
            self._seams_due = bool(self.seams)
            return Resumed(record.last_executed)
        if isinstance(record, Ack):
            self.last_acked = max(self.last_acked, record.seq)
            return Accepted(record.seq)
        if isinstance(record, Progress):
            if record.seq != self.last_executed + 1:
                self.state = "failed"
                return ProtocolViolation(f"controller executed move {record.seq} after {self.last_executed}")
            self.last_executed = record.seq
            self._released = max(self._released, record.seq)
            return Executed(record.seq, self.count)
        if isinstance(record, Done):
            self.state = "done" if record.count == self.count == self.last_executed else "failed"
            return Finished(record.count) if self.state == "done" else ProtocolViolation(
                f"controller reports {record.count} moves done, expected {self.count}")
        if isinstance(record, Gate):
            if record.seq != self.last_executed + 1:
                self.state = "failed"
                return ProtocolViolation(f"controller waits before move {record.seq} after {self.last_executed}")
            self.gate_seq = record.seq if record.seq > self._released else 0
            return AtGate(record.seq)
        if isinstance(record, Restart):
            if record.seq != self.last_executed + 1:
                self.state = "failed"
                return ProtocolViolation(f"controller restarted move {record.seq} after {self.last_executed}")
            return Restarted(record.seq, record.restarts)
        if isinstance(record, Error) and record.code == records.CODE_STOPPED:
            # A STOP that answered a gate: halted before that move.
            self.last_executed, self.state, self.gate_seq = record.seq - 1, "halted", 0
            return Stopped(record.seq - 1, record.reason)
        if isinstance(record, Error):
            self.state = "failed"
            return Refused(record.seq, record.reason)
        if isinstance(record, Halted):
            self.last_executed, self.state = record.last_executed, "halted"
            return Stopped(record.last_executed, record.reason)
        self.state = "failed"
        return ProtocolViolation(f"unexpected record kind {record.kind} from the controller")


def _override(percent) -> int:
    if isinstance(percent, bool) or not isinstance(percent, (int, float)) or not 1 <= percent <= 100:
        raise StreamProtocolError(f"speed override must be 1 to 100 %, got {percent!r}")
    return int(round(percent))

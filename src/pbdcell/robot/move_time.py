"""How long the controller may stay silent while it owes the gateway a report: a bound from the plan.

The resident program reports every move executed (PROGRESS) and waits at each move's gate.
Between two reports the arm runs one move and, at a seam's ends, the arc's own steps (pre-flow,
ignition tries, crater fill, burnback, post-flow) and, after an arc loss, its restarts. A
program paused on the controller (a motion alarm, a HOLD on the pendant, a run-time error)
keeps its link open and sends nothing more, so silence past this bound is the only sign the
gateway gets of it. Generous on purpose: a bound that fires on a slow but healthy move would
cry wolf; one that fires a minute late still ends a wait that had no end.
"""
from __future__ import annotations

import math

from pbdcell.robot import records

REACH_MM = 3000.0        # no straight move of an NS-16-sized arm is longer: the bound of a move whose start is unknown
SLOWEST_MM_S = 5.0       # a move without a speed of its own (a joint move) is taken as this slow
SLACK_FACTOR = 2.0       # acceleration, corner slow-down, a slow link: twice the path at its speed
MARGIN_S = 10.0          # the rest: the program's own reading and writing, the controller's scheduling
# After a stop sent to a stalled controller: how long it still has to answer before the run ends
# unconfirmed. A live controller answers a STOP within a move's reading; this only ends a wait
# for a program that will never read it.
STOP_CONFIRM_S = 5.0


def _length_um(start, move: records.Move) -> float:
    if start is None:
        return REACH_MM * 1000.0
    to = move.to_um
    if move.move_type == records.MOVE_TYPE_CODES["linear"]:
        return math.dist(start, to)
    # a circle through `via`, or a joint move's curve: never longer than pi/2 times the polyline
    # through the via point (a full circle is pi times its diameter, the polyline twice it)
    via = move.via_um if move.move_type == records.MOVE_TYPE_CODES["circular"] else to
    return math.pi / 2 * (math.dist(start, via) + math.dist(via, to))


def arc_margin_s(seams: list) -> float:
    """What a seam's start and end add, at most, from the ARC SETUP and SEAM records: every ignition
    try timing out, for the first strike and each restart, and the slowest seam's gas and crater
    times; 0 without welding records."""
    setup = next((r for r in seams if isinstance(r, records.ArcSetup)), None)
    schedules = [r for r in seams if isinstance(r, records.Seam)]
    if setup is None and not schedules:
        return 0.0
    ignition_ms = 0 if setup is None else setup.ignition_tries * setup.ignition_timeout_ms * (1 + setup.restarts_max)
    seam_ms = max((s.pre_flow_ms + s.post_flow_ms + s.burnback_ms + s.crater_ms for s in schedules), default=0)
    return (ignition_ms + seam_ms) / 1000.0


def silence_bounds_s(moves: list, seams: list = ()) -> list[float]:
    """Per move (index seq - 1), at 100 % override: how long the controller may be silent while it
    runs that move. The first move starts wherever the arm is, so it gets the arm's reach."""
    extra_s = arc_margin_s(list(seams)) + MARGIN_S
    bounds, start = [], None
    for move in moves:
        speed_mm_s = move.speed_um_s / 1000.0 if move.speed_um_s > 0 else SLOWEST_MM_S
        bounds.append(SLACK_FACTOR * _length_um(start, move) / 1000.0 / speed_mm_s + extra_s)
        start = move.to_um
    return bounds


def at_override(bound_s: float, override_percent: int) -> float:
    """A bound at a speed override: the motion part slows with it (the margin does not, but stays)."""
    return bound_s * 100.0 / max(1, int(override_percent))


class SilenceWatch:
    """The watchdog both transports run over one connection (socket) or one run (FTP): how long
    the controller has been silent, against the bound of the move it runs. Plain state and the
    caller's clock; the caller says what it heard, when it sent a stop, and whether a report is owed.

    `check` answers "stalled" once per silence past the bound, "unconfirmed" when a stop sent to a
    stalled controller has gone unanswered `stop_confirm_s` more, else None; `silent_s` and
    `bound_s` are what the last check measured. No bounds (a plan without moves): never a verdict.
    """

    def __init__(self, bounds_s, now: float, stop_confirm_s: float = STOP_CONFIRM_S) -> None:
        self.bounds_s, self.stop_confirm_s = list(bounds_s), stop_confirm_s
        self.heard_at, self.stalled_at, self.stop_sent_at = now, None, None
        self.silent_s = self.bound_s = 0.0

    def heard(self, now: float) -> None:
        self.heard_at, self.stalled_at = now, None

    def stop_sent(self, now: float) -> None:
        if self.stop_sent_at is None:
            self.stop_sent_at = now

    def check(self, now: float, executed: int, override_percent: int = 100) -> str | None:
        """`executed`: the last move reported executed (the next is the one running)."""
        if not self.bounds_s:
            return None
        self.silent_s = now - self.heard_at
        self.bound_s = at_override(self.bounds_s[min(executed, len(self.bounds_s) - 1)], override_percent)
        if self.stalled_at is None and self.silent_s > self.bound_s:
            self.stalled_at = now
            return "stalled"
        if (self.stalled_at is not None and self.stop_sent_at is not None
                and now - max(self.stalled_at, self.stop_sent_at) > self.stop_confirm_s):
            return "unconfirmed"
        return None

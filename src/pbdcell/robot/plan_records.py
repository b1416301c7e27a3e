"""A plan (dict, mm/deg/mm/s) to and from the record stream of `records`.

The plan's seams are numbered 1..k in order of first appearance (0 = no seam), since
PDL2 reads integers only. The plan tag is a CRC of the canonical plan JSON, so the
controller resumes only the very plan it was running.
"""
from __future__ import annotations

import json
import math
import zlib

from pbdcell.robot import records
from pbdcell.robot.records import Footer, Header, Move, RecordError


def plan_tag(plan: dict) -> int:
    """A 31-bit identity of the plan's content (fits a PDL2 INTEGER)."""
    canonical = json.dumps(plan, sort_keys=True, separators=(",", ":"), default=str)
    return zlib.crc32(canonical.encode("utf-8")) & 0x7FFFFFFF


def _fixed(values, scale: float, what: str, where: str) -> tuple[int, ...]:
    out = []
    for value in values:
        number = float(value)
        if not math.isfinite(number):
            raise RecordError(f"{where}: {what} has a non-finite value {value!r}")
        scaled = round(number * scale)
        if abs(scaled) >= 2 ** 31:
            raise RecordError(f"{where}: {what} value {value!r} does not fit a PDL2 INTEGER")
        out.append(scaled)
    return tuple(out)


def seam_numbers(plan: dict) -> dict:
    """Seam id -> 1..k in order of first appearance."""
    numbers: dict = {}
    for move in plan["moves"]:
        seam = move.get("seam")
        if seam is not None and seam not in numbers:
            numbers[seam] = len(numbers) + 1
    return numbers


def move_record(seq: int, move: dict, seam_number: int) -> Move:
    """One plan move (mm, deg, mm/s) as a fixed-point record; RecordError if it cannot be."""
    index = seq - 1
    where = f"move {index}"
    try:
        move_type = records.MOVE_TYPE_CODES[move["type"]]
    except KeyError:
        raise RecordError(f"move {index}: type {move.get('type')!r} is not joint, linear or circular") from None
    def triple(key: str):
        value = move.get(key)
        if value is None or len(value) != 3:
            raise RecordError(f"move {index}: {key!r} must be three numbers, got {value!r}")
        return value
    via = triple("via") if move["type"] == "circular" else (0.0, 0.0, 0.0)
    return Move(seq=seq, move_type=move_type,
                to_um=_fixed(triple("to"), 1000.0, "to", where),
                orientation_mdeg=_fixed(triple("orientation_zyz"), 1000.0, "orientation_zyz", where),
                via_um=_fixed(via, 1000.0, "via", where),
                speed_um_s=_fixed([move.get("speed", float("nan"))], 1000.0, "speed", where)[0],
                blend_um=_fixed([move.get("blend", 0.0)], 1000.0, "blend", where)[0],
                process=1 if move.get("process") else 0, seam=seam_number)


def plan_to_records(plan: dict, user_frame_in_base: tuple = (0, 0, 0, 0, 0, 0)) -> list:
    """Header, one Move per plan move, Footer.

    `user_frame_in_base` is the user frame's placement in the robot base as a Comau
    POS (x, y, z mm, a, e, r deg ZYZ), from the cell configuration.
    """
    moves = plan.get("moves")
    if not isinstance(moves, list) or not moves:
        raise RecordError("the plan has no moves")
    numbers = seam_numbers(plan)
    body = [move_record(i + 1, move, numbers.get(move.get("seam"), 0)) for i, move in enumerate(moves)]
    frame = _fixed(user_frame_in_base, 1000.0, "POS", "user frame in the robot base")
    tag = plan_tag(plan)
    return [Header(plan_tag=tag, count=len(body), seam_count=len(numbers), user_frame_um_mdeg=frame),
            *body, Footer(seq=len(body) + 1, count=len(body), plan_tag=tag)]


def encode_stream(record_list: list) -> bytes:
    """The records as the bytes of a plan file (FTP mode) or a stream (socket mode)."""
    return b"".join(records.encode(record) for record in record_list)


def parse_plan_file(data: bytes) -> tuple[Header, list[Move], Footer]:
    """Check a whole plan file (as the PDL2 FTP program does before moving) and split it."""
    lines = [line for line in data.split(b"\n") if line.strip()]
    if len(lines) < 2:
        raise RecordError("a plan file needs at least a header and a footer")
    decoded = []
    for number, line in enumerate(lines, start=1):
        try:
            decoded.append(records.decode(line))
        except RecordError as error:
            raise RecordError(f"line {number}: {error}") from None
    header, *moves, footer = decoded
    if not isinstance(header, Header):
        raise RecordError("line 1: the first record must be a header")
    if not isinstance(footer, Footer):
        raise RecordError(f"line {len(lines)}: the last record must be a footer (file truncated?)")
    for expected, move in enumerate(moves, start=1):
        if not isinstance(move, Move) or move.seq != expected:
            raise RecordError(f"line {expected + 1}: expected move {expected}, got {move}")
    if footer.count != header.count or len(moves) != header.count or footer.plan_tag != header.plan_tag:
        raise RecordError(f"header announces {header.count} moves, footer {footer.count}, file has {len(moves)}")
    return header, moves, footer

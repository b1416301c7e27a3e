"""FTP transfer of a plan file to the controller (stdlib ftplib), for the gateway.

The plan is stored under a temporary name and then renamed to `<name>.pbd`, so the
resident program never reads half a file. The controller logs its records to
`<name>.sts` (READY, ACK, PROGRESS..., then DONE, ERROR or HALTED), polled here. A stop
is a `<name>.stop` file, which the resident program looks for between moves.
"""
from __future__ import annotations

import ftplib
import io
import time

from pbdcell.errors import PbdError
from pbdcell.robot import move_time, records
from pbdcell.robot.interlock import Interlock
from pbdcell.robot.move_time import STOP_CONFIRM_S, SilenceWatch

PLAN_SUFFIX, STATUS_SUFFIX, STOP_SUFFIX, PART_SUFFIX = ".pbd", ".sts", ".stop", ".part"


class TransferError(PbdError):
    """The controller could not be reached, refused the plan, or the interlock forbids motion."""


def _emit(on_event, state: str, **fields) -> None:
    if on_event is not None:
        on_event({"state": state, "transport": "ftp", **fields})


def _connect(host: str, port: int, user: str, password: str, timeout_s: float) -> ftplib.FTP:
    ftp = ftplib.FTP()
    try:
        ftp.connect(host, port, timeout=timeout_s)
        ftp.login(user, password)
    except ftplib.all_errors as error:
        ftp.close()
        raise TransferError(f"cannot log in to the controller's FTP at {host}:{port}: {error}") from None
    return ftp


def _quiet_delete(ftp: ftplib.FTP, name: str) -> None:
    try:
        ftp.delete(name)
    except ftplib.error_perm:
        pass


def upload_plan(plan_file: bytes, name: str, host: str, port: int, user: str, password: str,
                interlock: Interlock, on_event=None, timeout_s: float = 10.0) -> None:
    """Upload `plan_file` as `<name>.pbd` by temporary name and rename: this starts the run."""
    if not interlock.motion_permitted:
        raise TransferError(f"not uploading: motion is not permitted ({interlock.why_not()})")
    ftp = _connect(host, port, user, password, timeout_s)
    try:
        _emit(on_event, "connected", host=host, port=port)
        for stale in (name + STATUS_SUFFIX, name + STOP_SUFFIX):
            _quiet_delete(ftp, stale)
        ftp.storbinary(f"STOR {name}{PART_SUFFIX}", io.BytesIO(plan_file))
        ftp.rename(name + PART_SUFFIX, name + PLAN_SUFFIX)
        _emit(on_event, "program_loaded", name=name + PLAN_SUFFIX, bytes=len(plan_file))
    except ftplib.all_errors as error:
        raise TransferError(f"uploading {name}{PLAN_SUFFIX} failed: {error}") from None
    finally:
        ftp.close()


def _read_status(ftp: ftplib.FTP, name: str) -> list:
    """The complete records of `<name>.sts` so far (a line still being written is left out)."""
    buffer = io.BytesIO()
    try:
        ftp.retrbinary(f"RETR {name}{STATUS_SUFFIX}", buffer.write)
    except ftplib.error_perm:
        return []   # not written yet
    complete = buffer.getvalue().rpartition(b"\n")[0]
    return [records.decode(line) for line in complete.split(b"\n") if line.strip()]


def request_stop(name: str, host: str, port: int, user: str, password: str, timeout_s: float = 10.0) -> None:
    ftp = _connect(host, port, user, password, timeout_s)
    try:
        ftp.storbinary(f"STOR {name}{STOP_SUFFIX}", io.BytesIO(b"stop\n"))
    except ftplib.all_errors as error:
        raise TransferError(f"could not send the stop file for {name}: {error}") from None
    finally:
        ftp.close()


def wait_for_outcome(name: str, host: str, port: int, user: str, password: str, interlock: Interlock,
                     on_event=None, poll_s: float = 0.1, timeout_s: float | None = None,
                     count: int | None = None, silence_bounds_s: list[float] | None = None,
                     stop_confirm_s: float = STOP_CONFIRM_S) -> records.Record:
    """Poll `<name>.sts` until the controller's last record is final; stop the run if the interlock drops.

    Emits `executing` for each move the controller reports executed. There is no limit on the
    run's length (a long weld program takes what it takes: giving up on it would leave the arm
    moving with the run reported over); what is bounded is the silence, with
    `silence_bounds_s` (per move, `pbdcell.robot.move_time`): a status file that has not grown
    for longer than the running move can take is a program paused on the controller (`stalled`,
    once), and a stop it does not answer within `stop_confirm_s` more ends the wait, halted and
    unconfirmed. `timeout_s`: an overall limit besides (tests), then TransferError.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    reported, restarts_seen = 0, 0   # restarts_seen: status records already looked at
    watch, heard_length = SilenceWatch(silence_bounds_s or (), time.monotonic(), stop_confirm_s), -1
    while deadline is None or time.monotonic() < deadline:
        if not interlock.motion_permitted and watch.stop_sent_at is None:
            request_stop(name, host, port, user, password)
            watch.stop_sent(time.monotonic())
        try:
            ftp = _connect(host, port, user, password, 10.0)
        except TransferError:
            time.sleep(poll_s)   # the controller may be restarting; it resumes the file itself
            continue
        try:
            log = _read_status(ftp, name)
        except records.RecordError as error:
            raise TransferError(f"controller status file {name}{STATUS_SUFFIX} is unreadable: {error}") from None
        except ftplib.all_errors:
            log = []
        finally:
            ftp.close()
        for index, record in enumerate(log):
            if isinstance(record, records.Progress) and record.seq > reported:
                reported = record.seq
                _emit(on_event, "executing", executed=record.seq, count=count)
            elif isinstance(record, records.Restart) and index >= restarts_seen:
                _emit(on_event, "arc_restart", seq=record.seq, restarts=record.restarts)
        restarts_seen = max(restarts_seen, len(log))
        final = log[-1] if log else None
        if isinstance(final, records.Done):
            _emit(on_event, "done", count=final.count)
            return final
        if isinstance(final, records.Error):
            _emit(on_event, "error", seq=final.seq, reason=final.reason)
            return final
        if isinstance(final, records.Halted):
            _emit(on_event, "halted", last_executed=final.last_executed, reason=final.reason)
            return final
        if len(log) != heard_length:
            watch.heard(time.monotonic())
            heard_length = len(log)
        else:
            verdict = watch.check(time.monotonic(), reported)
            if verdict == "stalled":
                _emit(on_event, "stalled", seq=reported + 1, silent_s=round(watch.silent_s, 1),
                      bound_s=round(watch.bound_s, 1))
            elif verdict == "unconfirmed":
                _emit(on_event, "halted", last_executed=reported, confirmed=False,
                      reason=f"stop not confirmed: the controller's status file has not changed for "
                             f"{watch.silent_s:.0f} s (its program is paused or hung there); the arm is not known "
                             f"to be at rest, see the teach pendant")
                return records.Halted(last_executed=reported, code=records.CODE_STOPPED)
        time.sleep(poll_s)
    raise TransferError(f"no outcome from the controller for {name}{PLAN_SUFFIX} within {timeout_s:g} s")


def run_plan_ftp(plan_file: bytes, name: str, host: str, port: int, user: str, password: str,
                 interlock: Interlock, on_event=None, timeout_s: float | None = None,
                 silence_bounds_s: list[float] | None = None) -> records.Record:
    """Upload and wait: the whole FTP-mode run. Returns the controller's final record.
    The silence bounds come from the plan file's moves unless given."""
    try:
        header = records.decode(plan_file.split(b"\n", 1)[0])
    except records.RecordError as error:
        raise TransferError(f"not a plan file: {error}") from None
    count = header.count if isinstance(header, records.Header) else None
    if silence_bounds_s is None:
        plan_records = []
        for line in plan_file.splitlines()[1:]:
            try:
                plan_records.append(records.decode(line))
            except records.RecordError:
                pass  # the controller judges the file (and refuses it before any motion); the bounds skip the line
        silence_bounds_s = move_time.silence_bounds_s(
            [r for r in plan_records if isinstance(r, records.Move)],
            [r for r in plan_records if isinstance(r, (records.Seam, records.ArcSetup))])
    upload_plan(plan_file, name, host, port, user, password, interlock, on_event)
    return wait_for_outcome(name, host, port, user, password, interlock, on_event, timeout_s=timeout_s, count=count,
                            silence_bounds_s=silence_bounds_s)

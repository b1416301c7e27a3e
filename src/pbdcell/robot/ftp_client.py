"""FTP transfer of a plan file to the controller (stdlib ftplib), for the gateway.

The plan is stored under a temporary name and then renamed to `<name>.pbd`, so the
resident program never reads half a file. The controller's outcome is one record in
`<name>.sts` (DONE or ERROR or HALTED), polled here. A stop is a `<name>.stop` file,
which the resident program looks for between moves.
"""
from __future__ import annotations

import ftplib
import io
import time

from pbdcell.errors import PbdError
from pbdcell.robot import records
from pbdcell.robot.interlock import Interlock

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


def _read_status(ftp: ftplib.FTP, name: str):
    buffer = io.BytesIO()
    try:
        ftp.retrbinary(f"RETR {name}{STATUS_SUFFIX}", buffer.write)
    except ftplib.error_perm:
        return None   # not written yet
    return records.decode(buffer.getvalue()) if buffer.getvalue().strip() else None


def request_stop(name: str, host: str, port: int, user: str, password: str, timeout_s: float = 10.0) -> None:
    ftp = _connect(host, port, user, password, timeout_s)
    try:
        ftp.storbinary(f"STOR {name}{STOP_SUFFIX}", io.BytesIO(b"stop\n"))
    except ftplib.all_errors as error:
        raise TransferError(f"could not send the stop file for {name}: {error}") from None
    finally:
        ftp.close()


def wait_for_outcome(name: str, host: str, port: int, user: str, password: str, interlock: Interlock,
                     on_event=None, poll_s: float = 0.1, timeout_s: float = 600.0) -> records.Record:
    """Poll `<name>.sts` until the controller reports; stop the run if the interlock drops."""
    deadline = time.monotonic() + timeout_s
    stop_sent = False
    while time.monotonic() < deadline:
        if not interlock.motion_permitted and not stop_sent:
            request_stop(name, host, port, user, password)
            stop_sent = True
        try:
            ftp = _connect(host, port, user, password, 10.0)
        except TransferError:
            time.sleep(poll_s)   # the controller may be restarting; it resumes the file itself
            continue
        try:
            status = _read_status(ftp, name)
        except records.RecordError as error:
            raise TransferError(f"controller status file is unreadable: {error}") from None
        except ftplib.all_errors:
            status = None
        finally:
            ftp.close()
        if isinstance(status, records.Done):
            _emit(on_event, "done", count=status.count)
            return status
        if isinstance(status, (records.Error, records.Halted)):
            _emit(on_event, "error" if isinstance(status, records.Error) else "halted", reason=status.reason,
                  seq=getattr(status, "seq", getattr(status, "last_executed", 0)))
            return status
        time.sleep(poll_s)
    raise TransferError(f"no outcome from the controller for {name}{PLAN_SUFFIX} within {timeout_s:g} s")


def run_plan_ftp(plan_file: bytes, name: str, host: str, port: int, user: str, password: str,
                 interlock: Interlock, on_event=None, timeout_s: float = 600.0) -> records.Record:
    """Upload and wait: the whole FTP-mode run. Returns the controller's final record."""
    upload_plan(plan_file, name, host, port, user, password, interlock, on_event)
    return wait_for_outcome(name, host, port, user, password, interlock, on_event, timeout_s=timeout_s)

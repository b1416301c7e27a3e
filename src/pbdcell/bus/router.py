"""`pbdcell router`: a Zenoh router in a Python process: development, tests, and the offline cell router.

It is the router of the eclipse-zenoh wheel the services use, at the version
docker/constraints.txt pins, the same Zenoh release as the official image
(eclipse/zenoh:1.10.2) and as zenohd built from its crate (docker/build-zenohd.sh): the same
routing, authentication and access-control code, reading the same JSON5 configuration.
tests/acl runs one suite against either (PBD_TEST_ZENOHD). What it lacks is what the cell does
not use: zenohd's plugins (REST, storages; the cell router must not host REST, see
docs/deployment.md), and about half of zenohd's peak forwarding rate, far above the cell's
traffic. So it is the router of the offline path (image pbdcell-router); the official
image or the opt-in zenohd build replace it with no other change.

Refused logins and access-control denials exist only in Zenoh's own (Rust) log, which
writes to file descriptor 1: the router points that descriptor at a pipe, reads it on a
thread and logs each refusal and denial as a JSON line on stderr, at most a few alike per
minute (`pbdcell.bus.router_log`). RUST_LOG, if set, replaces the filter that selects them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time

import zenoh

from pbdcell.bus import signals
from pbdcell.bus.logs import StructLog, setup_logging
from pbdcell.bus.router_log import (ZENOH_LOG_FILTER, AclDecisions, Peers, RouterEvent, Throttle, parse_line,
                                    throttle_key)


def router_config(listen: list[str], config_file: str | None = None) -> zenoh.Config:
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


_REPORTS = {"login_refused": "refused login", "access_denied": "access denied", "zenoh_warning": "zenoh"}
REPORTS_PER_MINUTE = 5  # alike reports per minute (same peer host and reason, same user, message and key)


def report(log: StructLog, event: RouterEvent, held_back: int) -> None:
    fields = {k: v for k, v in event.fields.items() if v is not None}
    if held_back:
        fields["similar_suppressed"] = held_back
    log.warning(_REPORTS[event.kind], **fields)


def relay_zenoh_log(read_fd: int, log: StructLog, throttle: Throttle, lock: threading.Lock) -> None:
    """Read Zenoh's log lines from the pipe until it closes; report what concerns security."""
    peers, decisions = Peers(), AclDecisions()
    with os.fdopen(read_fd, "r", errors="replace") as lines:
        for line in lines:
            try:
                event = parse_line(line)
                event = event and peers.see(event)
                event = event and decisions.see(event)
                if event is None:
                    continue
                with lock:
                    allowed, held_back = throttle.offer(throttle_key(event), time.monotonic())
                if allowed:
                    report(log, event, held_back)
            except Exception:  # never stop reading: a full pipe would block Zenoh's own threads
                log.error("could not read zenoh's log line", exc_info=True)


def capture_zenoh_log(log: StructLog, throttle: Throttle, lock: threading.Lock) -> None:
    """Zenoh's tracing output goes to fd 1: make fd 1 a pipe read by `relay_zenoh_log`."""
    read_fd, write_fd = os.pipe()
    sys.stdout.flush()
    os.dup2(write_fd, 1)
    os.close(write_fd)
    threading.Thread(target=relay_zenoh_log, args=(read_fd, log, throttle, lock), name="zenoh-log",
                     daemon=True).start()
    zenoh.init_log_from_env_or(ZENOH_LOG_FILTER)


def summarise_held_back(log: StructLog, throttle: Throttle, lock: threading.Lock) -> None:
    with lock:
        due = throttle.pending(time.monotonic())
    for key, count in due:
        log.warning("suppressed similar reports", kind=key[0], about=[str(k) for k in key[1:]], count=count)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell router", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--listen", "-l", action="append", default=[],
                        help="endpoint to listen on (repeatable), default tcp/127.0.0.1:7447")
    parser.add_argument("--config", "-c", help="Zenoh JSON5 router configuration (auth, ACL)")
    args = parser.parse_args(argv)
    listen = args.listen or ([] if args.config else ["tcp/127.0.0.1:7447"])
    log = setup_logging("router")
    throttle, lock = Throttle(burst=REPORTS_PER_MINUTE, period_s=60.0), threading.Lock()
    capture_zenoh_log(log, throttle, lock)
    signals.install()
    try:
        session = zenoh.open(router_config(listen, args.config))
    except zenoh.ZError as error:
        print(f"pbdcell router: cannot start: {error}", file=sys.stderr)
        return 1
    try:
        log.info("listening", endpoints=listen, zid=str(session.zid()))
        while not signals.wait(1.0):
            summarise_held_back(log, throttle, lock)
    finally:
        session.close()
    return 0

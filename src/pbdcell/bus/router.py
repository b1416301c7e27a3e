"""`pbdcell router`: a Zenoh router in a Python process, for development and tests.

Production runs the official zenohd of the same minor version with the same JSON5
configuration file (authentication, access control); this process reads that file too.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

import zenoh

from pbdcell.bus.logs import setup_logging


def router_config(listen: list[str], config_file: str | None = None) -> zenoh.Config:
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell router", description=__doc__)
    parser.add_argument("--listen", "-l", action="append", default=[],
                        help="endpoint to listen on (repeatable), default tcp/127.0.0.1:7447")
    parser.add_argument("--config", "-c", help="Zenoh JSON5 router configuration (auth, ACL)")
    args = parser.parse_args(argv)
    listen = args.listen or ([] if args.config else ["tcp/127.0.0.1:7447"])
    log = setup_logging("router")
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = zenoh.open(router_config(listen, args.config))
    except zenoh.ZError as error:
        print(f"pbdcell router: cannot start: {error}", file=sys.stderr)
        return 1
    try:
        log.info("listening", endpoints=listen, zid=str(session.zid()))
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    return 0

"""The floor under the tip latency: plain Zenoh over the same two router passes, no pbdcell code.

Same topology as bench/tip_latency.py (a source process -> router -> a relay process ->
router -> this subscriber; Python clients, express publishers, callbacks on Zenoh's receive
thread), same rate, but the source sends only a timestamp and the relay re-publishes it as
is: no NatNet, no msgpack, no tracking. What pbdcell adds is the difference.

    .venv/bin/python bench/zenoh_two_hops.py [--rate-hz 120] [--seconds 20] [--zenohd PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import zenoh

SOURCE_KEY, RELAYED_KEY = "bench/two-hops/source", "bench/two-hops/relayed"


def client_session(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def source(endpoint: str, rate_hz: float, count: int, phase_ns: int | None = None) -> None:
    """`count` timestamps at `rate_hz`; with `phase_ns`, on the wall-clock grid phase_ns + k / rate_hz
    (bench/tip_latency.py puts the floor between the simulated Motive's frames that way)."""
    with client_session(endpoint) as session:
        publisher = session.declare_publisher(SOURCE_KEY, express=True)
        time.sleep(1.0)
        period_ns = int(1e9 / rate_hz)
        now_ns = time.time_ns()
        if phase_ns is None:
            phase_ns = now_ns
        next_ns = phase_ns + (max(0, now_ns - phase_ns) // period_ns + 1) * period_ns
        for _ in range(count):
            time.sleep(max(0.0, (next_ns - time.time_ns()) / 1e9))
            publisher.put(str(time.time_ns()).encode())
            next_ns += period_ns
        time.sleep(0.5)


def relay(endpoint: str) -> None:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with client_session(endpoint) as session:
        publisher = session.declare_publisher(RELAYED_KEY, express=True)
        subscriber = session.declare_subscriber(
            SOURCE_KEY, zenoh.handlers.Callback(lambda s: publisher.put(s.payload.to_bytes()), indirect=False))
        stop.wait()
        subscriber.undeclare()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(rate_hz: float, seconds: float, zenohd: str | None = None) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    logs = tempfile.mkdtemp(prefix="pbdcell-two-hops-")
    procs = []

    def start(name: str, command: list[str]) -> subprocess.Popen:
        log = open(os.path.join(logs, name + ".log"), "wb")
        procs.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT))
        return procs[-1]

    this = [sys.executable, os.path.abspath(__file__)]
    if zenohd:
        start("zenohd", [zenohd, "-l", endpoint, "--no-multicast-scouting"])
    else:
        start("router", [sys.executable, "-m", "pbdcell", "router", "--listen", endpoint])
    time.sleep(1.0)
    latencies_ns = []
    session = client_session(endpoint)
    subscriber = session.declare_subscriber(RELAYED_KEY, zenoh.handlers.Callback(
        lambda s: latencies_ns.append(time.time_ns() - int(s.payload.to_bytes())), indirect=False))
    start("relay", [*this, "--role", "relay", "--endpoint", endpoint])
    time.sleep(1.5)
    count = int(rate_hz * (seconds + 1.0))
    start("source", [*this, "--role", "source", "--endpoint", endpoint, "--rate-hz", str(rate_hz),
                     "--count", str(count)]).wait(seconds + 60)
    time.sleep(0.5)
    subscriber.undeclare()
    session.close()
    for proc in reversed(procs):
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    steady = np.array(latencies_ns[int(rate_hz):]) / 1e6  # the first second warms up, as in tip_latency
    return summary(steady, zenohd, rate_hz, count, len(latencies_ns))


def summary(steady_ms: np.ndarray, zenohd: str | None, rate_hz: float, sent: int, received: int) -> dict:
    """What `report` prints of a floor run (here, or beside the cell in bench/tip_latency.py)."""
    return {"router": "zenohd" if zenohd else "pbdcell router", "rate_hz": rate_hz, "sent": sent,
            "received": received, "samples": int(len(steady_ms)),
            "p50_ms": float(np.percentile(steady_ms, 50)), "p90_ms": float(np.percentile(steady_ms, 90)),
            "p99_ms": float(np.percentile(steady_ms, 99)), "max_ms": float(steady_ms.max())}


def report(result: dict) -> None:
    print(f"plain Zenoh, two router passes, {result['rate_hz']:.0f} Hz via {result['router']}: "
          f"{result['samples']} samples; p50 {result['p50_ms']:.3f} ms, p90 {result['p90_ms']:.3f}, "
          f"p99 {result['p99_ms']:.3f}, max {result['max_ms']:.3f}; received {result['received']} of {result['sent']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--role", choices=["bench", "source", "relay"], default="bench")
    parser.add_argument("--endpoint")
    parser.add_argument("--rate-hz", type=float, default=120.0)
    parser.add_argument("--count", type=int, default=0)
    parser.add_argument("--phase-ns", type=int, help="source: send on this wall-clock grid (ns since the epoch)")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--zenohd", help="path of a zenohd binary to use as the router")
    args = parser.parse_args()
    if args.role == "source":
        source(args.endpoint, args.rate_hz, args.count, args.phase_ns)
    elif args.role == "relay":
        relay(args.endpoint)
    else:
        report(run(args.rate_hz, args.seconds, args.zenohd))


if __name__ == "__main__":
    main()

"""`pbdcell up`: the whole cell as local processes, simulated by default.

Starts a Zenoh router, the simulated Motive and the services, writes each one's
log under `--log-dir`, restarts any child that crashes (the router too), prints the live tip pose
once a second, and stops everything on Ctrl-C (SIGINT) or SIGTERM.
"""
from __future__ import annotations

import argparse
import os
import queue
import secrets
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from pydantic import Field

from pbdcell.errors import PbdError

from pbdcell.bus import signals
from pbdcell.storage.database import EXIT_STATE_UNUSABLE

RESTART_BACKOFF_S = (1.0, 2.0, 5.0, 10.0)


@dataclass
class Child:
    name: str
    args: list[str]
    restart: bool = True
    proc: subprocess.Popen | None = None
    restarts: int = 0
    next_start: float = 0.0
    log: object = field(default=None, repr=False)


def cell_children(args: argparse.Namespace) -> list[Child]:
    natnet = ["--command-port", str(args.natnet_port), "--data-port", str(args.natnet_port + 1)]
    return [
        # Restarted like the rest: the services reconnect to a new router on their own.
        Child("router", ["router", "--listen", f"tcp/127.0.0.1:{args.router_port}"]),
        Child("sim", ["sim", "--scenario", args.scenario, "--rate-hz", str(args.rate_hz), "--unicast",
                      "--cell-profile", args.cell_profile,
                      "--bind", "127.0.0.1", "--natnet-version", args.natnet_version, "--publish-truth", "--wait-for-client",
                      *natnet]),
        Child("capture", ["capture", "--source", "natnet", "--unicast", "--server", "127.0.0.1",
                          "--interface", "127.0.0.1", *natnet]),
        Child("tracker", ["tracker", "--fixture-reference-path", f"{args.state_dir}/fixture-reference.json"]),
        Child("calibrator", ["calibrator", "--db-path", f"{args.state_dir}/calibrator.sqlite"]),
        Child("planner", ["planner", "--db-path", f"{args.state_dir}/planner.sqlite"]),
        Child("sim-robot", ["sim-robot", "--ftp-port", str(args.robot_ftp_port), "--tcp-port", str(args.robot_tcp_port),
                            "--root", f"{args.state_dir}/controller-ud", "--cell-profile", args.cell_profile]),
        Child("robot-gateway", ["robot-gateway", "--ftp-port", str(args.robot_ftp_port),
                                "--tcp-port", str(args.robot_tcp_port), "--db-path", f"{args.state_dir}/gateway.sqlite"]),
        Child("ui", ["ui", "--host", "127.0.0.1", "--port", str(args.ui_port),
                     "--accounts-file", str(Path(args.state_dir) / "ui-accounts.toml"), "--qualify-dir", args.qualify_dir]),
    ]


def dev_operator_account(state_dir: Path) -> tuple[str, str]:
    """The development cell's operator login, made once with a random password (kept beside the hash)."""
    accounts, secret = state_dir / "ui-accounts.toml", state_dir / "ui-operator-password.txt"
    if not accounts.exists() or not secret.exists():
        state_dir.mkdir(parents=True, exist_ok=True)
        password = secrets.token_urlsafe(12)
        hashed = subprocess.run([sys.executable, "-m", "pbdcell", "ui", "hash-password", "--stdin"], input=password,
                                capture_output=True, text=True, check=True).stdout.strip()
        accounts.write_text(f"[accounts.operator]\n{hashed}\n")
        secret.write_text(password + "\n")
        secret.chmod(0o600)
    return "operator", secret.read_text().strip()


class Cell:
    def __init__(self, children: list[Child], env: dict[str, str], log_dir: Path) -> None:
        self.children, self.env, self.log_dir = children, env, log_dir
        log_dir.mkdir(parents=True, exist_ok=True)

    def start(self, child: Child) -> None:
        if child.log is None:
            child.log = open(self.log_dir / f"{child.name}.log", "ab")
        child.proc = subprocess.Popen([sys.executable, "-m", "pbdcell", *child.args], env=self.env,
                                      stdout=child.log, stderr=subprocess.STDOUT, start_new_session=True)
        print(f"[up] started {child.name} (pid {child.proc.pid})", flush=True)

    def supervise(self) -> None:
        now = time.monotonic()
        for child in self.children:
            if child.proc is None or child.proc.poll() is None:
                continue
            code = child.proc.returncode
            if code == EXIT_STATE_UNUSABLE:
                # Its database cannot be opened or written: a restart cannot help, say so once.
                print(f"[up] {child.name} cannot use its state directory (exit {code}); not restarted, "
                      f"see {self.log_dir / child.name}.log", flush=True)
                child.proc = None
                continue
            if not child.restart:
                raise SystemExit(f"[up] {child.name} exited with code {code}; see {self.log_dir / child.name}.log")
            if child.next_start == 0.0:
                delay = RESTART_BACKOFF_S[min(child.restarts, len(RESTART_BACKOFF_S) - 1)]
                child.next_start = now + delay
                print(f"[up] {child.name} exited with code {code}; restarting in {delay:.0f} s", flush=True)
            elif now >= child.next_start:
                child.restarts += 1
                child.next_start = 0.0
                self.start(child)

    def stop(self) -> None:
        running = [c for c in reversed(self.children) if c.proc and c.proc.poll() is None]
        for child in running:
            child.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for child in running:
            try:
                child.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"[up] {child.name} did not stop; killing it", flush=True)
                child.proc.kill()
                child.proc.wait()
        for child in self.children:
            if child.log:
                child.log.close()


def watch_tips(env: dict[str, str], stop: threading.Event) -> None:
    """Print the latest tip pose once a second (the newcomer's proof that the cell works)."""
    from pbdcell.bus.config import load_bus_config
    from pbdcell.bus.contract import TOPICS
    from pbdcell.bus.logs import StructLog
    from pbdcell.bus.service import open_service
    import logging

    bus = load_bus_config(env)
    latest: queue.Queue = queue.Queue(maxsize=1)
    count = [0]

    def on_tip(tip: dict) -> None:
        count[0] += 1
        try:
            latest.get_nowait()
        except queue.Empty:
            pass
        latest.put_nowait(tip)

    with open_service("up", bus, StructLog(logging.getLogger("pbdcell.up"))) as svc:
        svc.subscribe(TOPICS["tip_pose"], on_tip, inline=True)
        last = 0
        while not stop.wait(1.0):
            try:
                tip = latest.get_nowait()
            except queue.Empty:
                print("[up] waiting for tip poses...", flush=True)
                continue
            x, y, z = tip["tip_mm"]
            print(f"[up] tip {x:9.3f} {y:9.3f} {z:9.3f} mm  frame {tip['frame']:>7}  "
                  f"{count[0] - last:4d} Hz  residual {tip['residual_mm']:.3f} mm", flush=True)
            last = count[0]


def main(argv: list[str]) -> int:
    from pbdcell.bus.config import CellId, argument_type, port_argument, rate_argument

    parser = argparse.ArgumentParser(prog="pbdcell up", description=__doc__,
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--router-port", type=port_argument, default=7447, help="the Zenoh router's TCP port on loopback")
    parser.add_argument("--natnet-port", type=argument_type(Annotated[int, Field(ge=1, le=65534)], "port"),
                        default=1510, help="NatNet command port (data port is +1)")
    parser.add_argument("--natnet-version", default="3.0", help="the NatNet version the simulated Motive speaks "
                        "(docs/natnet-codec.md)")
    parser.add_argument("--robot-ftp-port", type=port_argument, default=2121, help="simulated controller's FTP port")
    parser.add_argument("--robot-tcp-port", type=port_argument, default=5151, help="simulated controller's socket port")
    parser.add_argument("--ui-port", type=port_argument, default=8080, help="the web UI's port on loopback")
    parser.add_argument("--qualify-dir", default="var/qualify", help="where the UI finds qualification reports")
    parser.add_argument("--scenario", default="demo", help="what the virtual operator does: demo (calibration, "
                        "seams, again and again) or one scenario of docs/simulation.md")
    parser.add_argument("--rate-hz", type=rate_argument, default=120.0, help="the simulated Motive's frame rate")
    parser.add_argument("--cell-profile", choices=("ideal", "paper"), default="ideal",
                        help="error profile of the simulated cell: the simulated Motive's scenarios (pbdcell sim "
                             "--cell-profile) and the simulated robot's pen trace (pbdcell sim-robot --cell-profile); "
                             "docs/simulation.md")
    parser.add_argument("--cell", type=argument_type(CellId, "cell"), default=os.environ.get("PBD_CELL_ID", "cell1"),
                        help="the cell id in every bus key (PBD_CELL_ID)")
    parser.add_argument("--log-dir", default="var/logs", help="one log file per service")
    parser.add_argument("--state-dir", default="var/state", help="where the services keep their databases")
    parser.add_argument("--quiet", action="store_true", help="do not print tip poses")
    args = parser.parse_args(argv)
    from pbdcell.natnet.versions import parse_version
    from pbdcell.simulation.playback import SCENARIOS

    try:
        parse_version(args.natnet_version)
    except PbdError as error:
        parser.error(f"argument --natnet-version: {error}")
    if args.scenario not in SCENARIOS:
        parser.error(f"argument --scenario: unknown scenario {args.scenario!r}; one of {', '.join(SCENARIOS)}")
    env = {**os.environ, "PBD_CELL_ID": args.cell, "PBD_ZENOH_CONNECT": f"tcp/127.0.0.1:{args.router_port}"}
    cell = Cell(cell_children(args), env, Path(args.log_dir))
    # Signals only note the stop (pbdcell.bus.signals: a handler taking a lock deadlocked under a burst).
    signals.install()
    stop = threading.Event()  # for the tip printer's thread
    signals.notify(stop)
    print(f"[up] cell {args.cell!r}: logs in {args.log_dir}/; Ctrl-C stops everything", flush=True)
    try:
        user, password = dev_operator_account(Path(args.state_dir))
    except OSError as error:
        print(f"[up] cannot use the state directory {args.state_dir}: {error.strerror or error}", file=sys.stderr)
        return EXIT_STATE_UNUSABLE
    print(f"[up] web UI: http://127.0.0.1:{args.ui_port}/  (operator login: {user} / {password})", flush=True)
    tips = None
    try:
        for child in cell.children:
            cell.start(child)
            if child.name == "router":
                time.sleep(0.5)
        if not args.quiet:
            tips = threading.Thread(target=watch_tips, args=(env, stop), daemon=True)
            tips.start()
        while not signals.wait(0.2):
            cell.supervise()
    except SystemExit as exit_:
        print(exit_, file=sys.stderr)
        return 1
    finally:
        print("[up] stopping", flush=True)
        stop.set()
        cell.stop()
        if tips is not None:
            tips.join(timeout=3.0)  # its session must close before the interpreter exits, or exit hangs
    return 0

"""`pbdcell sim`: a simulated Motive on UDP, playing a virtual operator.

On the wire it behaves like Motive: it answers CONNECT, DISCOVERY, model-definition
and FrameRate requests on the command port and streams FRAMEOFDATA at the frame rate
in the NatNet version asked for, to the multicast group or to each unicast client.
With `--publish-truth` it also joins the bus as `sim` and publishes the ground truth
of every frame, so tests and the UI can compare the cell's output with the truth; there
it also serves `clamp_pointer`: the pointer taken into the simulated robot's tool, seen
at each pose the robot reports on `robot_tcp` (docs/simulation.md).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import select
import socket
import sys
import threading
import time
from pathlib import Path

from pbdcell import natnet
from pbdcell.errors import PbdError
from pbdcell.natnet.server_protocol import NatNetServer, ServerIdentity
from pbdcell.natnet.versions import parse_version
from pbdcell.simulation import playback
from pbdcell.simulation.realcell.profile import PROFILES

# What a V120:Trio over USB reports: exposure to transmit ~5.5 ms, of which ~0.9 ms in software.
SYSTEM_LATENCY_S = 0.0055
SOFTWARE_LATENCY_S = 0.00088


class TruthOut:
    """Ground truth on the bus (optional): per frame, and the whole scenario at its start."""

    def __init__(self, svc) -> None:
        from pbdcell.bus.contract import TOPICS

        self.truth = svc.publisher(TOPICS["sim_truth"])
        self.scenario = svc.publisher(TOPICS["sim_scenario"], latched=True)

    def frame(self, number: int, step: playback.Step) -> None:
        from pbdcell.bus.contract import SIM_SCENARIO, SIM_TRUTH

        if step.scenario_truth is not None:
            self.scenario.send(SIM_SCENARIO.build(scenario=step.scenario, started_frame=number,
                                                  truth=step.scenario_truth))
        self.truth.send(SIM_TRUTH.build(frame=number, scenario=step.scenario, tip_mm=step.tip_mm,
                                        phase=step.phase, seam=step.seam))


class ClampError(PbdError):
    """A clamp_pointer command the simulator cannot follow."""


class ToolClamp:
    """`clamp_pointer` and the robot's poses: while the pointer is clamped, each `robot_tcp` (the
    robot parked after a move) puts it at that pose. The latest pose is kept while unclamped too,
    so a clamp after the robot has moved starts at the right place. Both callbacks run on bus
    threads; the lock keeps a pose that arrives during a release from clamping the pointer again."""

    def __init__(self, frames: playback.Playback) -> None:
        self.frames = frames
        self._lock = threading.Lock()
        self._latest: dict | None = None  # the last robot_tcp message
        self._clamped = False

    def on_tcp(self, message: dict) -> None:
        with self._lock:
            self._latest = message
            if self._clamped:
                self._hold(message)

    def clamp_pointer(self, args: dict, operator: str | None) -> dict:
        clamped = args.get("clamped")
        if not isinstance(clamped, bool):
            raise ClampError("clamp_pointer needs clamped: true (into the robot's tool) or false (back in the hand)")
        with self._lock:
            if clamped and not self._clamped:
                if self._latest is None:
                    self.frames.clamp_in_tool()
                else:
                    self._hold(self._latest)
            elif not clamped and self._clamped:
                self.frames.release_tool()
            self._clamped = clamped
            return {"clamped": clamped, "pose_known": self._latest is not None}

    def _hold(self, message: dict) -> None:
        from pbdcell.simulation.realcell.held import tool_heading_rad

        self.frames.hold_in_tool([float(v) for v in message["position_mm"]],
                                 tool_heading_rad(message.get("orientation_zyz_deg")))


def data_socket(bind: str, port: int, multicast: bool) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if multicast:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(bind))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    sock.bind((bind, port))
    return sock


def playback_of(args: argparse.Namespace) -> playback.Playback:
    return playback.Playback(args.scenario, rate_hz=args.rate_hz, seed=args.seed, loop=not args.once,
                             faults=not args.no_faults, cell_profile=args.cell_profile)


def stream(args: argparse.Namespace, stop: threading.Event, truth: TruthOut | None,
           frames: playback.Playback) -> int:
    version = parse_version(args.natnet_version)
    identity = ServerIdentity(version=version, data_port=args.data_port, multicast=not args.unicast,
                              multicast_address=args.multicast_group, frame_rate_hz=args.rate_hz)
    server = NatNetServer(identity, model_definitions=frames.model_definitions())
    command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    command.bind((args.bind, args.command_port))
    data = data_socket(args.bind, args.data_port, multicast=not args.unicast) if not args.unicast else None
    print(json.dumps({"msg": "streaming", "scenario": args.scenario, "natnet_version": "%d.%d" % version,
                      "rate_hz": args.rate_hz, "command": f"{args.bind}:{args.command_port}",
                      "mode": "unicast" if args.unicast else f"multicast {args.multicast_group}:{args.data_port}"}),
          file=sys.stderr, flush=True)
    if data is not None and version < (3, 0):
        # NatNet 2.x servers announce themselves on the data channel when the stream starts.
        data.sendto(server.server_info(), (args.multicast_group, args.data_port))
    # --wait-for-client: the virtual operator starts once the cell watches (unicast), so a capture
    # that connects late (a slow start, a restart) misses no stroke of the scenario.
    waiting = args.unicast and args.wait_for_client
    period = 1.0 / (args.rate_hz * args.speed)
    start = time.monotonic()
    sent = 0
    packet: bytes | None = None  # the next frame, ready to go out at its due time
    prepared = False
    try:
        while not stop.is_set() and (args.frames == 0 or sent < args.frames):
            due = start + sent * period
            # Each frame is built half a period before it is due, never just after a send: on a
            # shared host the cell is busy with the frame just sent, and a real Motive runs on its
            # own PC, so its work must not compete with the cell's.
            wake = due - period / 2 if not prepared else due
            timeout = 0.5 if waiting else max(0.0, wake - time.monotonic())
            ready, _, _ = select.select([command], [], [], timeout)
            if ready:
                with contextlib.suppress(ConnectionRefusedError):
                    request, sender = command.recvfrom(65535)
                    for reply in server.receive(request, sender, time.monotonic()):
                        command.sendto(reply, sender)
                if waiting and server.unicast_clients(time.monotonic()):
                    waiting, start = False, time.monotonic()
                continue
            if waiting:
                continue
            if not prepared:
                step = frames.next()
                if step is None:
                    break
                packet = None if step.frame is None else natnet.encode(
                    with_timestamps(step.frame, sent, args.rate_hz, due, identity), server.version)
                if truth is not None:
                    truth.frame(sent, step)
                prepared = True
                continue
            if packet is not None:
                if data is not None:
                    data.sendto(packet, (args.multicast_group, args.data_port))
                for client in server.unicast_clients(time.monotonic()):
                    with contextlib.suppress(OSError):
                        command.sendto(packet, client)
            sent += 1
            prepared = False
    finally:
        command.close()
        if data is not None:
            data.close()
    return 0


def with_timestamps(frame: dict, number: int, rate_hz: float, send_time: float, identity: ServerIdentity) -> dict:
    clock = identity.clock_frequency_hz
    transmit = int(send_time * clock)
    return {**frame, "frame": number, "timestamp": number / rate_hz,
            "camera_mid_exposure": transmit - int(SYSTEM_LATENCY_S * clock),
            "camera_data_received": transmit - int(SOFTWARE_LATENCY_S * clock),
            "transmit_timestamp": transmit}


def main(argv: list[str]) -> int:
    from pbdcell.bus.config import count_argument, port_argument, positive_argument, rate_argument

    parser = argparse.ArgumentParser(prog="pbdcell sim", description=__doc__)
    parser.add_argument("--scenario", default="demo", help=f"one of: {', '.join(playback.SCENARIOS)}")
    parser.add_argument("--seed", type=count_argument, default=0)
    parser.add_argument("--rate-hz", type=rate_argument, default=120.0, help="frame rate (V120:Trio: 120)")
    parser.add_argument("--speed", type=positive_argument, default=1.0,
                        help="real-time factor: 2 streams twice as fast (timestamps stay at the frame rate)")
    parser.add_argument("--natnet-version", default="3.0",
                        help="NatNet version to stream, 2.5 to 4.x (newer than 4.2: announced as given, "
                             "streamed in the 4.2 layout)")
    parser.add_argument("--bind", default="127.0.0.1", help="the server's address")
    parser.add_argument("--command-port", type=port_argument, default=natnet.DEFAULT_COMMAND_PORT)
    parser.add_argument("--data-port", type=port_argument, default=natnet.DEFAULT_DATA_PORT)
    parser.add_argument("--multicast-group", default=natnet.DEFAULT_MULTICAST_ADDRESS)
    parser.add_argument("--unicast", action="store_true", help="stream to connected clients instead of multicast")
    parser.add_argument("--once", action="store_true", help="play the scenario once, then stop")
    parser.add_argument("--wait-for-client", action="store_true",
                        help="unicast: start playing when the first client connects (no stroke is missed)")
    parser.add_argument("--no-faults", action="store_true", help="no occlusions, dropouts or ghost markers")
    parser.add_argument("--cell-profile", choices=sorted(PROFILES), default="ideal",
                        help="error sources of the simulated cell: ideal (the published tip noise only, default) or "
                             "paper (the published real cell: operator, work, mocap, pointer errors)")
    parser.add_argument("--frames", type=count_argument, default=0, help="stop after N frames (0: never)")
    parser.add_argument("--truth-out", help="write the scenario's ground truth (JSON) to this file")
    parser.add_argument("--publish-truth", action="store_true", help="join the bus and publish the ground truth")
    args = parser.parse_args(argv)
    if args.scenario not in playback.SCENARIOS:
        print(f"pbdcell sim: unknown scenario {args.scenario!r}; one of {', '.join(playback.SCENARIOS)}",
              file=sys.stderr)
        return 2
    try:
        parse_version(args.natnet_version)
    except natnet.NatNetError as error:
        print(f"pbdcell sim: {error}", file=sys.stderr)
        return 2
    if args.truth_out:
        try:
            Path(args.truth_out).write_text(json.dumps(playback.truth_document(args.scenario, args.rate_hz, args.seed,
                                                                               args.cell_profile),
                                                       indent=1, allow_nan=False))
        except OSError as error:
            print(f"pbdcell sim: cannot write {args.truth_out}: {error.strerror or error}", file=sys.stderr)
            return 1
    try:
        if not args.publish_truth:
            from pbdcell.bus import signals

            stop = threading.Event()
            signals.install()  # lock-free handlers; a thread sets `stop`
            signals.notify(stop)
            return stream(args, stop, None, playback_of(args))
        from pbdcell.bus.config import ConfigError, load_bus_config
        from pbdcell.bus.contract import TOPICS
        from pbdcell.bus.service import running

        try:
            bus = load_bus_config()
        except ConfigError as error:
            print(f"pbdcell sim: {error}", file=sys.stderr)
            return 2
        with running("sim", bus) as svc:
            truth = TruthOut(svc)
            frames = playback_of(args)
            clamp = ToolClamp(frames)
            # On the subscription's worker thread: a pose's held scenario is built there, not in the stream.
            svc.subscribe(TOPICS["robot_tcp"], clamp.on_tcp)
            svc.command("clamp_pointer", clamp.clamp_pointer)
            svc.ready()
            return stream(args, svc.stop, truth, frames)
    except OSError as error:  # the address cannot be bound or is not one (gaierror)
        print(f"pbdcell sim: cannot serve on {args.bind} (command port {args.command_port}, data port "
              f"{args.data_port}, group {args.multicast_group}): {error.strerror or error}", file=sys.stderr)
        return 1

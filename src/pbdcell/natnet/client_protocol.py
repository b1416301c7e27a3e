"""The NatNet client's side of the conversation with Motive, without sockets or clocks.

The capture service owns the sockets and the clock; it feeds every datagram it
receives (command or data socket) to `receive()` and sends whatever `poll()`
returns to the server's command port. This object learns the server's NatNet
version from SERVERINFO, requests model definitions at start and whenever Motive
flags that the tracked models changed, keeps a unicast stream alive, and counts
bad packets and lost frames instead of raising.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from pbdcell import natnet

# Frame params bit 1: "tracked model list changed" (NatNetTypes.h).
MODELS_CHANGED = 0x02
# A jump of more frame numbers than this is a restart or a looped take, not loss.
MAX_GAP = 10_000


@dataclass(frozen=True)
class ServerInfo:
    info: dict
    version: tuple[int, int]


@dataclass(frozen=True)
class Frame:
    message: dict
    version: tuple[int, int]


@dataclass(frozen=True)
class ModelDefinitions:
    message: dict


@dataclass(frozen=True)
class Response:
    message: dict


@dataclass(frozen=True)
class BadPacket:
    reason: str  # a countable category
    size: int
    detail: str = ""  # the codec's message


Event = ServerInfo | Frame | ModelDefinitions | Response | BadPacket


@dataclass
class ClientStats:
    packets: int = 0
    frames: int = 0
    bad_packets: int = 0
    bad_packet_reasons: Counter = field(default_factory=Counter)
    gaps: int = 0  # frame numbers never received
    before_version: int = 0  # multicast frames that arrived before SERVERINFO told how to read them


class NatNetClient:
    def __init__(self, *, unicast: bool = False, version: tuple[int, int] | None = None,
                 retry_s: float = 1.0, keepalive_s: float = 1.0) -> None:
        """`version` forces the decoding version (for servers that never send SERVERINFO)."""
        self.unicast = unicast
        self.version = version
        self.server: dict | None = None
        self.stats = ClientStats()
        self._retry_s, self._keepalive_s = retry_s, keepalive_s
        self._next_connect = 0.0
        self._next_keepalive = 0.0
        self._models_wanted = True
        self._last_frame: int | None = None

    @property
    def connected(self) -> bool:
        return self.server is not None

    def poll(self, now: float) -> list[bytes]:
        """Datagrams due for the server's command port at time `now` (seconds, any monotonic clock)."""
        out: list[bytes] = []
        if self.server is None:
            if now >= self._next_connect:
                out.append(natnet.encode({"message": "CONNECT"}, self.version or (3, 0)))
                self._next_connect = now + self._retry_s
            return out
        if self._models_wanted:
            out.append(natnet.encode({"message": "REQUEST_MODELDEF"}, self.version))
            self._models_wanted = False
        if self.unicast and now >= self._next_keepalive:
            out.append(natnet.encode({"message": "KEEPALIVE"}, self.version))
            self._next_keepalive = now + self._keepalive_s
        return out

    def request(self, command: str) -> bytes:
        """A NAT_REQUEST datagram (e.g. "FrameRate") for the command port."""
        return natnet.encode({"message": "REQUEST", "command": command}, self.version or (3, 0))

    def receive(self, data: bytes) -> list[Event]:
        self.stats.packets += 1
        try:
            message_id = natnet.peek_message_id(data)
            if message_id == natnet.NAT_SERVERINFO:
                return [self._on_server_info(data)]
            if self.version is None:
                self.stats.before_version += 1
                return []
            message = natnet.decode(data, self.version)
        except natnet.NatNetError as error:
            return [self._bad("malformed", data, str(error))]
        kind = message["message"]
        if kind == "FRAMEOFDATA":
            return self._on_frame(message)
        if kind == "MODELDEF":
            return [ModelDefinitions(message)]
        if kind in ("RESPONSE", "MESSAGESTRING", "UNRECOGNIZED_REQUEST", "ECHORESPONSE"):
            return [Response(message)]
        return []

    def _on_server_info(self, data: bytes) -> Event:
        # SERVERINFO's layout depends on the version it announces; try the 3.0+ layout first.
        for guess in ((3, 0), (2, 9)):
            try:
                info = natnet.decode(data, guess)
                break
            except natnet.NatNetError:
                continue
        else:
            return self._bad("bad_serverinfo", data)
        major, minor = info["natnet_version"][:2]
        if (major, minor) < (2, 5) or major > 4:
            return self._bad("unsupported_version", data)
        new_server = self.server is None or self.server.get("natnet_version") != info["natnet_version"]
        self.server = info
        self.version = (major, minor)
        if new_server:
            self._models_wanted = True
        return ServerInfo(info, self.version)

    def _on_frame(self, message: dict) -> list[Event]:
        self.stats.frames += 1
        number = message["frame"]
        if self._last_frame is not None and 1 < number - self._last_frame <= MAX_GAP:
            self.stats.gaps += number - self._last_frame - 1
        self._last_frame = number
        if message.get("params", 0) & MODELS_CHANGED:
            self._models_wanted = True
        return [Frame(message, self.version)]

    def _bad(self, reason: str, data: bytes, detail: str = "") -> BadPacket:
        self.stats.bad_packets += 1
        self.stats.bad_packet_reasons[reason] += 1
        return BadPacket(reason, len(data), detail)

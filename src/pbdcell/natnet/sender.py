"""The sSender family: SERVERINFO, CONNECT and DISCOVERY payloads.

sSender is a fixed 256-byte NUL-terminated name, uint8[4] app version and uint8[4] NatNet
version (264 B). Motive leaves uninitialised bytes after the name's NUL; they are kept as
hex (`app_name_garbage`, trailing zero bytes trimmed) so re-encoding is byte-exact.
SERVERINFO from a NatNet 3.0+ server appends clock frequency, data port, multicast flag
and group (279 B in all). A 4.x CONNECT may append sConnectionOptions (bool
subscribedDataOnly, uint8[4] requested bitstream version) and a few bytes more.
"""
from __future__ import annotations

from struct import Struct

from .errors import NatNetError
from .messages import DEFAULT_DATA_PORT, DEFAULT_MULTICAST_ADDRESS
from .versions import Layout
from .wire import TEXT_ENCODING, TEXT_ERRORS, encode_text, hex_bytes

NAME_FIELD = 256
SENDER = Struct("<256s4B4B")                  # 264 B
SERVER_EXTENSION = Struct("<QHB4B")           # clock Hz, data port, multicast, group (15 B)
CONNECTION_OPTIONS = Struct("<B4B")           # subscribedDataOnly, bitstream version (5 B)


def _split_name(field: bytes) -> tuple[str, str]:
    nul = field.find(b"\0")
    if nul < 0:
        return field.decode(TEXT_ENCODING, TEXT_ERRORS), ""
    return field[:nul].decode(TEXT_ENCODING, TEXT_ERRORS), field[nul + 1:].rstrip(b"\0").hex()


def _name_field(msg: dict) -> bytes:
    name = encode_text(msg.get("app_name") or "", "app_name")
    garbage = hex_bytes(msg.get("app_name_garbage"), "app_name_garbage")
    field = name if len(name) == NAME_FIELD and not garbage else name + b"\0" + garbage
    if len(field) > NAME_FIELD:
        raise NatNetError(f"app_name (plus its garbage) is {len(field)} bytes; the field holds {NAME_FIELD}")
    return field.ljust(NAME_FIELD, b"\0")


def _version4(msg: dict, key: str, default) -> tuple:
    value = msg.get(key)
    value = list(default) if value is None else list(value)
    if len(value) != 4 or not all(isinstance(v, int) and 0 <= v <= 255 for v in value):
        raise NatNetError(f"{key} must be 4 integers 0..255, got {msg.get(key)!r}")
    return tuple(value)


def _decode_sender(payload: bytes) -> dict:
    name, *versions = SENDER.unpack_from(payload)
    app_name, garbage = _split_name(name)
    out = {"app_name": app_name, "app_version": list(versions[:4]),
           "natnet_version": list(versions[4:])}
    if garbage:
        out["app_name_garbage"] = garbage
    return out


def _encode_sender(msg: dict, lay: Layout) -> bytes:
    own = (*lay.version, 0, 0)  # by default a sender speaks the version it is encoded for
    return SENDER.pack(_name_field(msg), *_version4(msg, "app_version", own),
                       *_version4(msg, "natnet_version", own))


def decode_serverinfo(payload: bytes) -> dict:
    # Decoded by length, not version: this message is how a client learns the version.
    if len(payload) not in (SENDER.size, SENDER.size + SERVER_EXTENSION.size):
        raise NatNetError(f"SERVERINFO payload is {len(payload)} bytes; expected {SENDER.size} "
                          f"(NatNet 2.x) or {SENDER.size + SERVER_EXTENSION.size} (3.0+)")
    out = {"message": "SERVERINFO", **_decode_sender(payload), "clock_frequency_hz": None,
           "data_port": None, "multicast": None, "multicast_address": None}
    if len(payload) > SENDER.size:
        clock, port, multicast, *group = SERVER_EXTENSION.unpack_from(payload, SENDER.size)
        out.update(clock_frequency_hz=clock, data_port=port, multicast=bool(multicast),
                   multicast_address=".".join(map(str, group)))
        if multicast > 1:  # a bool byte other than 0/1 is kept exactly
            out["multicast_byte"] = multicast
    return out


def _address(text) -> list[int]:
    try:
        parts = [int(p) for p in str(text).split(".")]
        if len(parts) != 4 or not all(0 <= p <= 255 for p in parts):
            raise ValueError
    except ValueError:
        raise NatNetError(f"multicast_address must be a dotted IPv4 address, got {text!r}") from None
    return parts


def encode_serverinfo(msg: dict, lay: Layout) -> bytes:
    out = _encode_sender(msg, lay)
    keys = ("clock_frequency_hz", "data_port", "multicast", "multicast_address")
    # Written when any field is given, or for 3.0+ unless the dict says null for all of
    # them (as decode does for a 264-byte SERVERINFO), so every packet re-encodes exactly.
    given = any(msg.get(k) is not None for k in keys)
    all_null = all(k in msg and msg[k] is None for k in keys)
    if given or (lay.server_extension and not all_null):
        multicast = msg.get("multicast_byte") or int(bool(msg.get("multicast")))
        clock = msg.get("clock_frequency_hz") or 0
        port = msg.get("data_port")
        port = DEFAULT_DATA_PORT if port is None else port
        group = _address(msg.get("multicast_address") or DEFAULT_MULTICAST_ADDRESS)
        try:
            out += SERVER_EXTENSION.pack(clock, port, multicast, *group)
        except Exception as error:  # struct.error / TypeError on bad field values
            raise NatNetError(f"SERVERINFO clock_frequency_hz/data_port: {error}") from None
    return out


def decode_hello(message: str, payload: bytes) -> dict:
    """CONNECT or DISCOVERY: an sSender, optional connection options, bytes kept verbatim."""
    if len(payload) < SENDER.size:  # e.g. an empty connect or TimSchneider's "Ping\0"
        return {"message": message, "payload": payload.hex()}
    out = {"message": message, **_decode_sender(payload),
           "subscribed_data_only": None, "bitstream_version": None}
    rest = payload[SENDER.size:]
    if len(rest) >= CONNECTION_OPTIONS.size:
        subscribed, *bitstream = CONNECTION_OPTIONS.unpack_from(rest)
        if subscribed > 1:
            out["subscribed_data_only_byte"] = subscribed
        out.update(subscribed_data_only=bool(subscribed), bitstream_version=bitstream)
        rest = rest[CONNECTION_OPTIONS.size:]
    if rest:
        out["trailing"] = rest.hex()
    return out


def encode_hello(msg: dict, lay: Layout) -> bytes:
    if msg.get("payload") is not None:
        return hex_bytes(msg["payload"], "payload")
    out = _encode_sender(msg, lay)
    if msg.get("subscribed_data_only") is not None or msg.get("bitstream_version") is not None:
        subscribed = msg.get("subscribed_data_only_byte") or int(bool(msg.get("subscribed_data_only")))
        out += CONNECTION_OPTIONS.pack(subscribed, *_version4(msg, "bitstream_version", (0, 0, 0, 0)))
    trailing = hex_bytes(msg.get("trailing"), "trailing")
    if len(out) == SENDER.size and len(trailing) >= CONNECTION_OPTIONS.size:
        # 5 bytes or more after the sSender would read back as connection options
        raise NatNetError("trailing bytes of 5 or more need the connection options "
                          "(subscribed_data_only, bitstream_version) before them")
    return out + trailing

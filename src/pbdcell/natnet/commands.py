"""The small command-channel messages: requests, responses, echo, strings, empty ones."""
from __future__ import annotations

import struct

from .errors import NatNetError
from .wire import TEXT_ENCODING, TEXT_ERRORS, U64, cstring, hex_bytes

ECHO_RESPONSE = struct.Struct("<QQ")
# Messages whose payload is empty; anything sent anyway is kept as hex.
EMPTY_MESSAGES = ("REQUEST_MODELDEF", "REQUEST_FRAMEOFDATA", "KEEPALIVE", "DISCONNECT",
                  "DISCONNECTBYTIMEOUT")
TEXT_FIELDS = {"REQUEST": "command", "MESSAGESTRING": "text"}
# A 4-byte RESPONSE is an int32 or a float32 and the wire does not say which. Integers
# answered by Motive are small (0, 1, counts, modes); a float's bit pattern read as int32
# is beyond +-2**24 unless the float is denormal, so that threshold tells them apart.
_SMALL_INT = 1 << 24


def _split_text(payload: bytes, message: str) -> tuple[str, str]:
    nul = payload.find(b"\0")
    if nul < 0:
        raise NatNetError(f"{message} string is not NUL-terminated")
    return payload[:nul].decode(TEXT_ENCODING, TEXT_ERRORS), payload[nul + 1:].hex()


def decode_text(message: str, payload: bytes) -> dict:
    text, trailing = _split_text(payload, message)
    out = {"message": message, TEXT_FIELDS[message]: text}
    if trailing:
        out["trailing"] = trailing
    return out


def encode_text_message(msg: dict) -> bytes:
    field = TEXT_FIELDS[msg["message"]]
    return cstring(msg.get(field) or "", field) + hex_bytes(msg.get("trailing"), "trailing")


def decode_response(payload: bytes) -> dict:
    if len(payload) == 4:
        (as_int,) = struct.unpack("<i", payload)
        if -_SMALL_INT < as_int < _SMALL_INT:
            return {"message": "RESPONSE", "value": as_int, "value_type": "int"}
        return {"message": "RESPONSE", "value": struct.unpack("<f", payload)[0], "value_type": "float"}
    if b"\0" not in payload:
        return {"message": "RESPONSE", "value": payload.hex(), "value_type": "bytes"}
    text, trailing = _split_text(payload, "RESPONSE")
    out = {"message": "RESPONSE", "value": text, "value_type": "string"}
    if trailing:
        out["trailing"] = trailing
    return out


def encode_response(msg: dict) -> bytes:
    value, kind = msg.get("value"), msg.get("value_type")
    if kind is None:
        kind = ("string" if isinstance(value, str) else "float" if isinstance(value, float)
                else "int" if isinstance(value, int) else None)
    try:
        if kind == "int":
            return struct.pack("<i", value)
        if kind == "float":
            return struct.pack("<f", value)
    except (struct.error, TypeError) as error:
        raise NatNetError(f"RESPONSE value {value!r} as {kind}: {error}") from None
    if kind == "string":
        return cstring(value, "RESPONSE value") + hex_bytes(msg.get("trailing"), "trailing")
    if kind == "bytes":
        return hex_bytes(value, "RESPONSE value")
    raise NatNetError(f"RESPONSE value must be an int, float or str (or value_type 'bytes'), got {value!r}")


def decode_echo(message: str, payload: bytes) -> dict:
    if message == "ECHOREQUEST":
        if len(payload) != 8:
            raise NatNetError(f"ECHOREQUEST payload is {len(payload)} bytes, expected 8")
        return {"message": message, "client_timestamp": U64.unpack(payload)[0]}
    if len(payload) != 16:
        raise NatNetError(f"ECHORESPONSE payload is {len(payload)} bytes, expected 16")
    client, server = ECHO_RESPONSE.unpack(payload)
    return {"message": message, "client_timestamp": client, "server_ticks": server}


def encode_echo(msg: dict) -> bytes:
    try:
        if msg["message"] == "ECHOREQUEST":
            return U64.pack(msg.get("client_timestamp") or 0)
        return ECHO_RESPONSE.pack(msg.get("client_timestamp") or 0, msg.get("server_ticks") or 0)
    except (struct.error, TypeError) as error:
        raise NatNetError(f"{msg['message']} timestamps must be integers 0..2**64-1: {error}") from None


def decode_raw(message: str, payload: bytes) -> dict:
    """Empty requests and UNRECOGNIZED_REQUEST (whose payload is stale server memory)."""
    out = {"message": message}
    if payload:
        out["payload"] = payload.hex()
    return out


def encode_raw(msg: dict) -> bytes:
    return hex_bytes(msg.get("payload"), "payload")

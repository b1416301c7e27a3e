"""Shared wire primitives: precompiled structs, bounded reads, NUL-terminated strings.

Decoders read with `unpack_from` at an explicit offset and let `struct.error` signal a
truncated packet (the codec turns it into NatNetError); every count is checked against
the bytes that remain *before* anything is allocated for it.
"""
from __future__ import annotations

from struct import Struct

from .errors import NatNetError

I32 = Struct("<i")
U16 = Struct("<H")
U32x2 = Struct("<II")
U64 = Struct("<Q")
F32 = Struct("<f")
VEC3 = Struct("<3f")
QUAT = Struct("<4f")
HEADER = Struct("<HH")

TEXT_ENCODING = "utf-8"
# surrogateescape keeps any byte string round-trippable through str (and through JSON).
TEXT_ERRORS = "surrogateescape"


def check_count(count: int, item_size: int, offset: int, end: int, what: str) -> None:
    """Refuse a count that is negative or cannot fit in the bytes that remain."""
    if count < 0 or count * item_size > end - offset:
        raise NatNetError(
            f"{what}: count {count} does not fit in the {end - offset} bytes left "
            f"(needs at least {item_size} bytes each)")


def read_cstring(data, offset: int, end: int, what: str) -> tuple[str, int]:
    """A NUL-terminated string at offset; returns (text, offset after the NUL)."""
    nul = data.find(b"\0", offset, end)
    if nul < 0:
        raise NatNetError(f"{what}: string at byte {offset} has no terminating NUL")
    return bytes(data[offset:nul]).decode(TEXT_ENCODING, TEXT_ERRORS), nul + 1


def encode_text(text, what: str) -> bytes:
    if not isinstance(text, str):
        raise NatNetError(f"{what} must be a string, got {type(text).__name__}")
    raw = text.encode(TEXT_ENCODING, TEXT_ERRORS)
    if b"\0" in raw:
        raise NatNetError(f"{what} must not contain a NUL character")
    return raw


def cstring(text, what: str) -> bytes:
    return encode_text(text, what) + b"\0"


def hex_bytes(value, what: str) -> bytes:
    """Bytes kept verbatim in a message dict travel as hex strings (JSON-able)."""
    if value is None:
        return b""
    if isinstance(value, (bytes, bytearray)):
        return bytes(value)
    try:
        return bytes.fromhex(value)
    except (TypeError, ValueError):
        raise NatNetError(f"{what} must be a hex string, got {value!r}") from None

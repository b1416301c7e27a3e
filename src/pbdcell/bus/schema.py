"""Message schemas: plain dicts on the wire, msgpack-encoded, checked on both ends.

Every message carries `schema` (its name) and `v` (its major version). A decoder
accepts any message of the same name and major version, ignores fields it does not
know (so a publisher may add optional fields without breaking subscribers) and
refuses one whose required fields are missing or of the wrong type. A schema may also
read older majors (`reads`): such a message is checked against its own schema, then
upgraded to the current shape, so subscribers only ever see the current one.

Packed arrays (`packed_vec3`, `packed_int32`) travel as msgpack bin: little-endian,
row-major, float64 x, y, z per row or int32 per row (read them with np.frombuffer).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import msgpack

from pbdcell.errors import PbdError

MSGPACK = "application/msgpack"


class MessageError(PbdError):
    """A message that does not match its schema."""


def _is_number(value: Any) -> bool:
    kind = type(value)
    if kind is float or kind is int:  # the usual case, decided without isinstance
        return True
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_vector(value: Any, size: int) -> bool:
    kind = type(value)
    if not (kind is list or kind is tuple or isinstance(value, (list, tuple))) or len(value) != size:
        return False
    for item in value:
        item_kind = type(item)
        if item_kind is not float and item_kind is not int and not _is_number(item):
            return False
    return True


def _is_int(value: Any) -> bool:
    return type(value) is int or (isinstance(value, int) and not isinstance(value, bool))


_KIND_CHECKS = {
    "int": _is_int,
    "float": _is_number,
    "finite": lambda v: _is_number(v) and math.isfinite(v),
    "str": lambda v: isinstance(v, str),
    "bool": lambda v: isinstance(v, bool),
    "vec3": lambda v: _is_vector(v, 3),
    "quat": lambda v: _is_vector(v, 4),
    "mat3": lambda v: isinstance(v, (list, tuple)) and len(v) == 3 and all(_is_vector(r, 3) for r in v),
    "vec3_list": lambda v: isinstance(v, (list, tuple)) and all(_is_vector(p, 3) for p in v),
    "list": lambda v: isinstance(v, (list, tuple)),
    "packed_vec3": lambda v: type(v) is bytes and len(v) % 24 == 0,   # float64 (N, 3)
    "packed_int32": lambda v: type(v) is bytes and len(v) % 4 == 0,   # int32 (N,)
    "dict": lambda v: isinstance(v, dict),
    "any": lambda v: True,
}

_MISSING = object()


@dataclass(frozen=True)
class Field:
    name: str
    kind: str
    doc: str
    required: bool = True
    nullable: bool = False

    def __post_init__(self) -> None:
        if self.kind not in _KIND_CHECKS:
            raise ValueError(f"unknown field kind {self.kind!r}")

    def check(self, value: Any) -> bool:
        if value is None:
            return self.nullable
        return _KIND_CHECKS[self.kind](value)


@dataclass(frozen=True)
class Schema:
    name: str
    version: int
    doc: str
    fields: tuple[Field, ...] = field(default_factory=tuple)
    # Older majors still read: (schema of that major, function turning its message into this shape).
    reads: tuple[tuple["Schema", Callable[[dict], dict]], ...] = ()
    # Checks across fields (e.g. two packed arrays of one length): the problem, or None.
    consistent: Callable[[dict], str | None] | None = None
    # (name, kind check, required, nullable, Field) per field, looked up once: check runs on every message
    _checks: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        checks = tuple((f.name, _KIND_CHECKS[f.kind], f.required, f.nullable, f) for f in self.fields)
        object.__setattr__(self, "_checks", checks)

    @property
    def encoding(self) -> str:
        return f"{MSGPACK};{self.name}.v{self.version}"

    def build(self, **values: Any) -> dict:
        """A checked message of this schema from keyword fields."""
        message = {"schema": self.name, "v": self.version, **values}
        if "schema" in values or "v" in values:
            return self.check(message)
        return self._check_fields(message)  # name and version are ours: only the fields need checking

    def check(self, message: Any) -> dict:
        if not isinstance(message, dict):
            raise MessageError(f"{self.name}: expected a map, got {type(message).__name__}")
        if message.get("schema") != self.name:
            raise MessageError(f"expected schema {self.name!r}, got {message.get('schema')!r}")
        if message.get("v") != self.version:
            for older, upgrade in self.reads:
                if message.get("v") == older.version:
                    return self._check_fields(upgrade(older.check(message)))
            spoken = ", ".join(f"v{v}" for v in sorted({self.version, *(s.version for s, _ in self.reads)}))
            raise MessageError(f"{self.name}: version {message.get('v')!r} not supported (reads {spoken})")
        return self._check_fields(message)

    def _check_fields(self, message: dict) -> dict:
        get = message.get
        for name, is_valid, required, nullable, f in self._checks:
            value = get(name, _MISSING)
            if value is _MISSING:
                if required:
                    raise MessageError(f"{self.name}: missing field {name!r}")
                continue
            if value is None:
                if nullable:
                    continue
            elif is_valid(value):
                continue
            raise MessageError(f"{self.name}: field {name!r} is not a valid {f.kind}: {value!r:.80}")
        if self.consistent is not None:
            problem = self.consistent(message)
            if problem:
                raise MessageError(f"{self.name}: {problem}")
        return message

    def encode(self, message: dict, *, checked: bool = False) -> bytes:
        """msgpack bytes of a checked message; `checked`: it comes straight from `build` (which
        checked it), so the frame path does not check each frame and tip twice."""
        return msgpack.packb(message if checked else self.check(message), use_bin_type=True, default=_plain)

    def decode(self, payload: bytes) -> dict:
        try:
            message = msgpack.unpackb(payload, raw=False, strict_map_key=False)
        except (ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as error:
            raise MessageError(f"{self.name}: not msgpack ({error})") from None
        return self.check(message)


def _plain(value: Any) -> Any:
    """msgpack's fallback for numpy values and tuples-in-disguise (results of library functions)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    raise TypeError(f"cannot encode {type(value).__name__} in a message")


def decode_any(payload: bytes) -> Any:
    """Decode a msgpack payload without a schema (for tools that watch every topic)."""
    try:
        return msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except (ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as error:
        raise MessageError(f"not msgpack ({error})") from None

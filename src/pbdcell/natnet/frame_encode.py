"""Plain-data frames (whole or partial) to the NAT_FRAMEOFDATA payload of a version."""
from __future__ import annotations

import struct

from .errors import NatNetError
from .frame import (
    FRAME_FLAGS, ID_COUNT, LM_25, LM_26, LM_30, MARKER_FLAGS, RB_HEAD, RB_RECORD, RB_TAIL_25,
    RB_TAIL_26, RIGID_BODY_FLAGS, suffix_struct,
)
from .versions import Layout
from .wire import I32, VEC3, cstring

_ENCODE_ERRORS = (struct.error, TypeError, ValueError, OverflowError, AttributeError, KeyError,
                  IndexError)


def _value(d: dict, key: str, default):
    value = d.get(key)
    return default if value is None else value


def _params(d: dict, flags) -> int:
    """Raw params, then every flag given explicitly (True/False) sets or clears its bit."""
    params = _value(d, "params", 0)
    for flag, bit in flags:
        state = d.get(flag)
        if state is not None:
            params = params | bit if state else params & ~bit
    # The SDK declares params as int16: accept its negative spelling, store the bit pattern.
    return params & 0xFFFF if -0x8000 <= params < 0 else params


def _items(msg: dict, key: str) -> list:
    items = msg.get(key)
    if items is None:
        return []
    if not isinstance(items, (list, tuple)):
        raise NatNetError(f"{key} must be a list, got {type(items).__name__}")
    return items


def _vec(values, n: int, what: str, default=None):
    if values is None:
        values = default if default is not None else (0.0,) * n
    if len(values) != n:
        raise NatNetError(f"{what} must have {n} numbers, got {len(values)}")
    return values


def _encode_rigid_body(rb: dict, lay: Layout, out: list) -> None:
    out.append(RB_HEAD.pack(_value(rb, "id", 0), *_vec(rb.get("position"), 3, "position"),
                            *_vec(rb.get("orientation"), 4, "orientation", (0.0, 0.0, 0.0, 1.0))))
    if lay.rigid_body_markers:
        markers = _items(rb, "markers")
        m = len(markers)
        ids = _items(rb, "marker_ids") or [0] * m
        sizes = _items(rb, "marker_sizes") or [0.0] * m
        if len(ids) != m or len(sizes) != m:
            raise NatNetError(f"rigid body {rb.get('id')}: markers, marker_ids and marker_sizes "
                              f"differ in length ({m}, {len(ids)}, {len(sizes)})")
        out.append(I32.pack(m))
        out += [VEC3.pack(*_vec(p, 3, "marker position")) for p in markers]
        out.append(struct.pack(f"<{m}i{m}f", *ids, *sizes))
    if lay.rigid_body_params:
        out.append(RB_TAIL_26.pack(_value(rb, "mean_error", 0.0), _params(rb, RIGID_BODY_FLAGS)))
    else:
        out.append(RB_TAIL_25.pack(_value(rb, "mean_error", 0.0)))


def _marker_record(marker: dict) -> tuple:
    id_ = marker.get("id")
    if id_ is None:
        id_ = (_value(marker, "model_id", 0) << 16) | (_value(marker, "marker_id", 0) & 0xFFFF)
    return (id_, *_vec(marker.get("position"), 3, "position"), _value(marker, "size", 0.0),
            _params(marker, MARKER_FLAGS), _value(marker, "residual", 0.0))


def _encode_each(items: list, what: str, encode_one) -> None:
    for i, item in enumerate(items):
        try:
            if not isinstance(item, dict):
                raise NatNetError(f"must be a dict, got {type(item).__name__}")
            encode_one(item)
        except NatNetError as error:
            raise NatNetError(f"{what}[{i}]: {error}") from None
        except _ENCODE_ERRORS as error:
            raise NatNetError(f"{what}[{i}]: {error}") from None


def encode_frame(msg: dict, lay: Layout) -> bytes:
    out: list[bytes] = []
    declared = msg.get("section_sizes") or {}

    def section(name: str, count: int, body: list[bytes]) -> None:
        joined = b"".join(body)
        out.append(I32.pack(count))
        if lay.section_sizes:
            out.append(I32.pack(declared.get(name, len(joined))))
        out.append(joined)

    try:
        out.append(I32.pack(_value(msg, "frame", 0)))
    except _ENCODE_ERRORS as error:
        raise NatNetError(f"frame (the frame number): {error}") from None

    body: list[bytes] = []
    marker_sets = _items(msg, "marker_sets")

    def marker_set(ms):
        points = _items(ms, "markers")
        body.append(cstring(_value(ms, "name", ""), "marker set name"))
        body.append(I32.pack(len(points)))
        body.extend(VEC3.pack(*_vec(p, 3, "marker position")) for p in points)
    _encode_each(marker_sets, "marker_sets", marker_set)
    section("marker_sets", len(marker_sets), body)

    body = []
    unlabeled = _items(msg, "unlabeled_markers")
    try:
        body = [VEC3.pack(*_vec(p, 3, "unlabeled marker")) for p in unlabeled]
    except _ENCODE_ERRORS as error:
        raise NatNetError(f"unlabeled_markers: {error}") from None
    section("unlabeled_markers", len(unlabeled), body)

    body = []
    bodies = _items(msg, "rigid_bodies")
    _encode_each(bodies, "rigid_bodies", lambda rb: _encode_rigid_body(rb, lay, body))
    section("rigid_bodies", len(bodies), body)

    body = []
    skeletons = _items(msg, "skeletons")

    def skeleton(sk):
        bones = _items(sk, "rigid_bodies")
        body.append(ID_COUNT.pack(_value(sk, "id", 0), len(bones)))
        _encode_each(bones, "rigid_bodies", lambda rb: _encode_rigid_body(rb, lay, body))
    _encode_each(skeletons, "skeletons", skeleton)
    section("skeletons", len(skeletons), body)

    if lay.assets:
        body = []
        assets = _items(msg, "assets")

        def asset(a):
            a_bodies, a_markers = _items(a, "rigid_bodies"), _items(a, "markers")
            body.append(ID_COUNT.pack(_value(a, "id", 0), len(a_bodies)))
            _encode_each(a_bodies, "rigid_bodies", lambda rb: body.append(RB_RECORD.pack(
                _value(rb, "id", 0), *_vec(rb.get("position"), 3, "position"),
                *_vec(rb.get("orientation"), 4, "orientation", (0.0, 0.0, 0.0, 1.0)),
                _value(rb, "mean_error", 0.0), _params(rb, RIGID_BODY_FLAGS))))
            body.append(I32.pack(len(a_markers)))
            _encode_each(a_markers, "markers",
                         lambda mk: body.append(LM_30.pack(*_marker_record(mk))))
        _encode_each(assets, "assets", asset)
        section("assets", len(assets), body)

    body = []
    labeled = _items(msg, "labeled_markers")
    n_fields = 7 if lay.labeled_marker_residual else 6 if lay.labeled_marker_params else 5
    st = LM_30 if n_fields == 7 else LM_26 if n_fields == 6 else LM_25
    _encode_each(labeled, "labeled_markers",
                 lambda mk: body.append(st.pack(*_marker_record(mk)[:n_fields])))
    section("labeled_markers", len(labeled), body)

    for name, present in (("force_plates", lay.force_plates), ("devices", lay.devices)):
        if not present:
            continue
        body = []
        items = _items(msg, name)

        def analog(item):
            channels = _items(item, "channels")
            body.append(ID_COUNT.pack(_value(item, "id", 0), len(channels)))
            for samples in channels:
                body.append(struct.pack(f"<i{len(samples)}f", len(samples), *samples))
        _encode_each(items, name, analog)
        section(name, len(items), body)

    st, names = suffix_struct(lay)
    values = {name: _value(msg, name, 0) for name in names}
    if "params" in values:
        values["params"] = _params(msg, FRAME_FLAGS)
    try:
        out.append(st.pack(*values.values(), 0))
    except _ENCODE_ERRORS as error:
        raise NatNetError(f"frame suffix ({', '.join(names)}): {error}") from None
    return b"".join(out)

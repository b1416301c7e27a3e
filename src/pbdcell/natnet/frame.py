"""NAT_FRAMEOFDATA payload: decode to plain data and encode back byte-exact.

Layout (section order as in the SDK samples; the version gates are in versions.Layout):
frame number, marker sets, legacy unlabeled ("other") markers, rigid bodies, skeletons,
assets (4.1+), labeled markers, force plates (2.9+), devices (2.11+), then the suffix
(latency < 3.0, timecode, timestamp, camera stamps 3.0+, precision stamp 4.1+, params,
end-of-data tag 0). From 4.1 every section count is followed by an int32 byte count.
"""
from __future__ import annotations

import struct
from functools import lru_cache
from struct import Struct

from .errors import NatNetError
from .versions import Layout
from .wire import I32, VEC3, check_count, cstring, read_cstring

RB_RECORD = Struct("<i3f4ffH")       # 3.0+ rigid body, also the 4.1 asset rigid body (38 B)
RB_HEAD = Struct("<i3f4f")           # id, position, orientation (32 B)
RB_TAIL_26 = Struct("<fH")           # 2.6-2.x: mean error, params
RB_TAIL_25 = Struct("<f")            # 2.5: mean error
LM_30 = Struct("<i4fHf")             # 3.0+ labeled marker, also the 4.1 asset marker (26 B)
LM_26 = Struct("<i4fH")
LM_25 = Struct("<i4f")
ID_COUNT = Struct("<ii")

SECTIONS = ("marker_sets", "unlabeled_markers", "rigid_bodies", "skeletons", "assets",
            "labeled_markers", "force_plates", "devices")
RIGID_BODY_FLAGS = (("tracking_valid", 0x01),)
MARKER_FLAGS = (("occluded", 0x01), ("point_cloud_solved", 0x02), ("model_solved", 0x04),
                ("has_model", 0x08), ("unlabeled", 0x10), ("active", 0x20))
FRAME_FLAGS = (("recording", 0x01), ("tracked_models_changed", 0x02))
_ENCODE_ERRORS = (struct.error, TypeError, ValueError, OverflowError, AttributeError, KeyError,
                  IndexError)


@lru_cache(maxsize=32)
def suffix_struct(lay: Layout) -> tuple[Struct, tuple[str, ...]]:
    fmt, names = "<", []
    if lay.latency:
        fmt += "f"
        names.append("latency")
    fmt += "II"
    names += ["timecode", "timecode_subframe"]
    if lay.timestamp:
        fmt += lay.timestamp
        names.append("timestamp")
    if lay.camera_timestamps:
        fmt += "QQQ"
        names += ["camera_mid_exposure", "camera_data_received", "transmit_timestamp"]
    if lay.precision_timestamp:
        fmt += "II"
        names += ["precision_timestamp_secs", "precision_timestamp_fraction"]
    if lay.frame_params:
        fmt += "H"
        names.append("params")
    fmt += "i"
    names.append("end_of_data")
    return Struct(fmt), tuple(names)


SUFFIX_FIELDS = ("latency", "timecode", "timecode_subframe", "timestamp", "camera_mid_exposure",
                 "camera_data_received", "transmit_timestamp", "precision_timestamp_secs",
                 "precision_timestamp_fraction", "params")


# ---------------------------------------------------------------- decoding

def _rigid_bodies(data, mv, off, end, n, lay, what):
    bodies = []
    append = bodies.append
    if not lay.rigid_body_markers:
        check_count(n, 38, off, end, what)
        stop = off + 38 * n
        for id_, x, y, z, qx, qy, qz, qw, err, params in RB_RECORD.iter_unpack(mv[off:stop]):
            append({"id": id_, "position": [x, y, z], "orientation": [qx, qy, qz, qw],
                    "mean_error": err, "params": params, "tracking_valid": bool(params & 1),
                    "markers": [], "marker_ids": [], "marker_sizes": []})
        return bodies, stop
    tail = RB_TAIL_26 if lay.rigid_body_params else RB_TAIL_25
    check_count(n, 36 + tail.size, off, end, what)
    for _ in range(n):
        id_, x, y, z, qx, qy, qz, qw = RB_HEAD.unpack_from(data, off)
        (m,) = I32.unpack_from(data, off + 32)
        off += 36
        check_count(m, 20, off, end, f"{what}: rigid body {id_} markers")
        markers = [list(p) for p in VEC3.iter_unpack(mv[off:off + 12 * m])]
        off += 12 * m
        ids = list(struct.unpack_from(f"<{m}i", data, off))
        sizes = list(struct.unpack_from(f"<{m}f", data, off + 4 * m))
        off += 8 * m
        if tail is RB_TAIL_26:
            err, params = tail.unpack_from(data, off)
            valid = bool(params & 1)
        else:
            (err,), params, valid = tail.unpack_from(data, off), None, None
        off += tail.size
        append({"id": id_, "position": [x, y, z], "orientation": [qx, qy, qz, qw],
                "mean_error": err, "params": params, "tracking_valid": valid,
                "markers": markers, "marker_ids": ids, "marker_sizes": sizes})
    return bodies, off


def _markers_with_flags(records):
    """Labeled (or asset) markers from (id, x, y, z, size, params, residual) records."""
    return [{"id": id_, "model_id": id_ >> 16, "marker_id": id_ & 0xFFFF, "position": [x, y, z],
             "size": size, "params": params, "residual": residual,
             "occluded": bool(params & 0x01), "point_cloud_solved": bool(params & 0x02),
             "model_solved": bool(params & 0x04), "has_model": bool(params & 0x08),
             "unlabeled": bool(params & 0x10), "active": bool(params & 0x20)}
            for id_, x, y, z, size, params, residual in records]


def _labeled_markers(mv, off, end, n, lay):
    st = LM_30 if lay.labeled_marker_residual else LM_26 if lay.labeled_marker_params else LM_25
    check_count(n, st.size, off, end, "labeled markers")
    stop = off + st.size * n
    records = st.iter_unpack(mv[off:stop])
    if st is LM_30:
        return _markers_with_flags(records), stop
    if st is LM_26:
        return _markers_with_flags(r + (None,) for r in records), stop
    return [{"id": id_, "model_id": id_ >> 16, "marker_id": id_ & 0xFFFF, "position": [x, y, z],
             "size": size, "params": None, "residual": None, "occluded": None,
             "point_cloud_solved": None, "model_solved": None, "has_model": None,
             "unlabeled": None, "active": None}
            for id_, x, y, z, size in records], stop


def _analog(data, off, end, n, what):
    """Force plates and devices share one shape: id, channels of float32 samples."""
    check_count(n, 8, off, end, what)
    items = []
    for _ in range(n):
        id_, n_channels = ID_COUNT.unpack_from(data, off)
        off += 8
        check_count(n_channels, 4, off, end, f"{what} {id_} channels")
        channels = []
        for _ in range(n_channels):
            (n_frames,) = I32.unpack_from(data, off)
            off += 4
            check_count(n_frames, 4, off, end, f"{what} {id_} samples")
            channels.append(list(struct.unpack_from(f"<{n_frames}f", data, off)))
            off += 4 * n_frames
        items.append({"id": id_, "channels": channels})
    return items, off


def _assets(data, mv, off, end, n):
    check_count(n, 12, off, end, "assets")
    assets = []
    for _ in range(n):
        id_, n_bodies = ID_COUNT.unpack_from(data, off)
        off += 8
        check_count(n_bodies, 38, off, end, f"asset {id_} rigid bodies")
        stop = off + 38 * n_bodies
        bodies = [{"id": b_id, "position": [x, y, z], "orientation": [qx, qy, qz, qw],
                   "mean_error": err, "params": params, "tracking_valid": bool(params & 1)}
                  for b_id, x, y, z, qx, qy, qz, qw, err, params
                  in RB_RECORD.iter_unpack(mv[off:stop])]
        (n_markers,) = I32.unpack_from(data, stop)
        off = stop + 4
        check_count(n_markers, 26, off, end, f"asset {id_} markers")
        stop = off + 26 * n_markers
        markers = _markers_with_flags(LM_30.iter_unpack(mv[off:stop]))
        off = stop
        assets.append({"id": id_, "rigid_bodies": bodies, "markers": markers})
    return assets, off


def decode_frame(data: bytes, off: int, end: int, lay: Layout) -> dict:
    """Decode the FRAMEOFDATA payload data[off:end]; struct.error means truncated."""
    mv = memoryview(data)
    sized = lay.section_sizes
    declared: dict[str, int] = {}
    frame: dict = {"message": "FRAMEOFDATA"}
    (frame["frame"],) = I32.unpack_from(data, off)
    off += 4

    def open_section(name, off):
        (n,) = I32.unpack_from(data, off)
        off += 4
        if sized:
            (declared[name],) = I32.unpack_from(data, off)
            off += 4
        return n, off

    n, off = open_section("marker_sets", off)
    start = off
    check_count(n, 5, off, end, "marker sets")
    marker_sets = []
    for _ in range(n):
        name, off = read_cstring(data, off, end, "marker set name")
        (m,) = I32.unpack_from(data, off)
        off += 4
        check_count(m, 12, off, end, f"marker set {name!r}")
        marker_sets.append({"name": name,
                            "markers": [list(p) for p in VEC3.iter_unpack(mv[off:off + 12 * m])]})
        off += 12 * m
    frame["marker_sets"] = marker_sets
    sizes = {"marker_sets": off - start}

    n, off = open_section("unlabeled_markers", off)
    check_count(n, 12, off, end, "unlabeled markers")
    frame["unlabeled_markers"] = [list(p) for p in VEC3.iter_unpack(mv[off:off + 12 * n])]
    off += 12 * n
    sizes["unlabeled_markers"] = 12 * n

    n, off = open_section("rigid_bodies", off)
    start = off
    frame["rigid_bodies"], off = _rigid_bodies(data, mv, off, end, n, lay, "rigid bodies")
    sizes["rigid_bodies"] = off - start

    n, off = open_section("skeletons", off)
    start = off
    check_count(n, 8, off, end, "skeletons")
    skeletons = []
    for _ in range(n):
        id_, n_bones = ID_COUNT.unpack_from(data, off)
        bones, off = _rigid_bodies(data, mv, off + 8, end, n_bones, lay, f"skeleton {id_} bones")
        skeletons.append({"id": id_, "rigid_bodies": bones})
    frame["skeletons"] = skeletons
    sizes["skeletons"] = off - start

    if lay.assets:
        n, off = open_section("assets", off)
        start = off
        frame["assets"], off = _assets(data, mv, off, end, n)
        sizes["assets"] = off - start
    else:
        frame["assets"] = []

    n, off = open_section("labeled_markers", off)
    start = off
    frame["labeled_markers"], off = _labeled_markers(mv, off, end, n, lay)
    sizes["labeled_markers"] = off - start

    for name, present in (("force_plates", lay.force_plates), ("devices", lay.devices)):
        if present:
            n, off = open_section(name, off)
            start = off
            frame[name], off = _analog(data, off, end, n, name.replace("_", " "))
            sizes[name] = off - start
        else:
            frame[name] = []

    st, names = suffix_struct(lay)
    values = dict.fromkeys(SUFFIX_FIELDS)
    values.update(zip(names, st.unpack_from(data, off)))
    off += st.size
    if values.pop("end_of_data") != 0:
        raise NatNetError("FRAMEOFDATA does not end with the end-of-data tag 0")
    if off != end:
        raise NatNetError(f"FRAMEOFDATA has {end - off} bytes left over after the end-of-data tag")
    frame.update(values)
    params = values["params"]
    for flag, bit in FRAME_FLAGS:
        frame[flag] = None if params is None else bool(params & bit)
    # A byte count that disagrees with the records is kept, so re-encoding stays exact.
    mismatched = {k: v for k, v in declared.items() if v != sizes[k]}
    if mismatched:
        frame["section_sizes"] = mismatched
    return frame


# ---------------------------------------------------------------- encoding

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
    values["end_of_data"] = 0
    if "params" in values:
        values["params"] = _params(msg, FRAME_FLAGS)
    try:
        out.append(st.pack(*(values[name] for name in names)))
    except _ENCODE_ERRORS as error:
        raise NatNetError(f"frame suffix ({', '.join(names[:-1])}): {error}") from None
    return b"".join(out)

"""NAT_MODELDEF payload (data descriptions): decode to plain data and encode back byte-exact.

int32 count, then per description: int32 type, [4.1+: int32 size in bytes], the body.
Types: 0 marker set, 1 rigid body, 2 skeleton, 3 force plate, 4 device, 5 camera,
6 asset. From 4.1 the size lets an unknown type be skipped (kept as raw hex); before 4.1
an unknown type cannot be skipped and is an error.
"""
from __future__ import annotations

import struct
from struct import Struct

from .errors import NatNetError
from .versions import Layout
from .wire import I32, QUAT, VEC3, check_count, cstring, hex_bytes, read_cstring

TYPE_NAMES = {0: "marker_set", 1: "rigid_body", 2: "skeleton", 3: "force_plate", 4: "device",
              5: "camera", 6: "asset"}
TYPE_IDS = {name: id_ for id_, name in TYPE_NAMES.items()}
RB_IDS_OFFSET = Struct("<ii3f")
FORCE_PLATE_GEOMETRY = Struct("<2f3f144f12f")    # width, length, origin, 12x12 calibration, 4x3 corners
THREE_INTS = Struct("<iii")
ASSET_MARKER = Struct("<i3ffH")
_ENCODE_ERRORS = (struct.error, TypeError, ValueError, OverflowError, AttributeError, KeyError,
                  IndexError)


def _names(data, off, end, what):
    (n,) = I32.unpack_from(data, off)
    off += 4
    check_count(n, 1, off, end, what)
    names = []
    for _ in range(n):
        name, off = read_cstring(data, off, end, what)
        names.append(name)
    return names, off


def _rigid_body(data, off, end, lay):
    name, off = read_cstring(data, off, end, "rigid body name")
    id_, parent, ox, oy, oz = RB_IDS_OFFSET.unpack_from(data, off)
    off += RB_IDS_OFFSET.size
    body = {"name": name, "id": id_, "parent_id": parent, "offset": [ox, oy, oz],
            "orientation_offset": None, "markers": []}
    if lay.rigid_body_description_quaternion:
        body["orientation_offset"] = list(QUAT.unpack_from(data, off))
        off += 16
    if lay.rigid_body_description_markers:
        (n,) = I32.unpack_from(data, off)
        off += 4
        check_count(n, 16, off, end, f"rigid body {name!r} markers")
        positions = [[*p] for p in VEC3.iter_unpack(memoryview(data)[off:off + 12 * n])]
        off += 12 * n
        labels = struct.unpack_from(f"<{n}i", data, off)
        off += 4 * n
        names = [None] * n
        if lay.rigid_body_description_names:
            for i in range(n):
                names[i], off = read_cstring(data, off, end, f"rigid body {name!r} marker name")
        body["markers"] = [{"position": p, "active_label": label, "name": marker_name}
                           for p, label, marker_name in zip(positions, labels, names)]
    return body, off


def _description(kind, data, off, end, lay):
    if kind == 0:
        name, off = read_cstring(data, off, end, "marker set name")
        markers, off = _names(data, off, end, f"marker set {name!r} marker names")
        return {"type": "marker_set", "name": name, "markers": markers}, off
    if kind == 1:
        body, off = _rigid_body(data, off, end, lay)
        return {"type": "rigid_body", **body}, off
    if kind == 2:
        name, off = read_cstring(data, off, end, "skeleton name")
        id_, n = struct.unpack_from("<ii", data, off)
        off += 8
        check_count(n, 21, off, end, f"skeleton {name!r} bones")
        bones = []
        for _ in range(n):
            bone, off = _rigid_body(data, off, end, lay)
            bones.append(bone)
        return {"type": "skeleton", "name": name, "id": id_, "bones": bones}, off
    if kind in (3, 4, 5) and not lay.device_descriptions:
        raise NatNetError(f"{TYPE_NAMES[kind]} descriptions are defined from NatNet 3.0 on, "
                          f"not in {lay.version[0]}.{lay.version[1]}")
    if kind == 3:
        (id_,) = I32.unpack_from(data, off)
        serial, off = read_cstring(data, off + 4, end, "force plate serial number")
        g = FORCE_PLATE_GEOMETRY.unpack_from(data, off)
        off += FORCE_PLATE_GEOMETRY.size
        plate_type, channel_type = struct.unpack_from("<ii", data, off)
        channels, off = _names(data, off + 8, end, "force plate channel names")
        return {"type": "force_plate", "id": id_, "serial_number": serial, "width": g[0],
                "length": g[1], "origin": list(g[2:5]),
                "calibration_matrix": [list(g[5 + 12 * r:17 + 12 * r]) for r in range(12)],
                "corners": [list(g[149 + 3 * c:152 + 3 * c]) for c in range(4)],
                "plate_type": plate_type, "channel_data_type": channel_type,
                "channels": channels}, off
    if kind == 4:
        (id_,) = I32.unpack_from(data, off)
        name, off = read_cstring(data, off + 4, end, "device name")
        serial, off = read_cstring(data, off, end, "device serial number")
        device_type, channel_type = struct.unpack_from("<ii", data, off)
        channels, off = _names(data, off + 8, end, "device channel names")
        return {"type": "device", "id": id_, "name": name, "serial_number": serial,
                "device_type": device_type, "channel_data_type": channel_type,
                "channels": channels}, off
    if kind == 5:
        name, off = read_cstring(data, off, end, "camera name")
        position, orientation = VEC3.unpack_from(data, off), QUAT.unpack_from(data, off + 12)
        return {"type": "camera", "name": name, "position": list(position),
                "orientation": list(orientation)}, off + 28
    if kind == 6 and lay.asset_descriptions:
        name, off = read_cstring(data, off, end, "asset name")
        asset_type, id_, n = THREE_INTS.unpack_from(data, off)
        off += 12
        check_count(n, 21, off, end, f"asset {name!r} rigid bodies")
        bodies = []
        for _ in range(n):
            body, off = _rigid_body(data, off, end, lay)
            bodies.append(body)
        (n,) = I32.unpack_from(data, off)
        off += 4
        check_count(n, 1 + ASSET_MARKER.size, off, end, f"asset {name!r} markers")
        markers = []
        for _ in range(n):
            marker_name, off = read_cstring(data, off, end, "asset marker name")
            m_id, x, y, z, size, params = ASSET_MARKER.unpack_from(data, off)
            off += ASSET_MARKER.size
            markers.append({"name": marker_name, "id": m_id, "position": [x, y, z],
                            "size": size, "params": params})
        return {"type": "asset", "name": name, "asset_type": asset_type, "id": id_,
                "rigid_bodies": bodies, "markers": markers}, off
    if kind == 6:
        raise NatNetError(f"asset descriptions are defined from NatNet 4.1 on, "
                          f"not in {lay.version[0]}.{lay.version[1]}")
    raise NatNetError(f"unknown data description type {kind} (NatNet "
                      f"{lay.version[0]}.{lay.version[1]} has no size field to skip it)")


def decode_modeldef(data: bytes, off: int, end: int, lay: Layout) -> dict:
    (n,) = I32.unpack_from(data, off)
    off += 4
    check_count(n, 4, off, end, "data descriptions")
    descriptions = []
    for _ in range(n):
        (kind,) = I32.unpack_from(data, off)
        off += 4
        if lay.description_sizes:
            (size,) = I32.unpack_from(data, off)
            off += 4
            if kind not in TYPE_NAMES:
                check_count(size, 1, off, end, f"description of unknown type {kind}")
                descriptions.append({"type": "unknown", "type_id": kind,
                                     "payload": bytes(data[off:off + size]).hex()})
                off += size
                continue
        start = off
        description, off = _description(kind, data, off, end, lay)
        # A size that disagrees with the body is kept, so re-encoding stays exact.
        if lay.description_sizes and size != off - start:
            description["size_in_bytes"] = size
        descriptions.append(description)
    if off != end:
        raise NatNetError(f"MODELDEF has {end - off} bytes left over after {n} descriptions")
    return {"message": "MODELDEF", "descriptions": descriptions}


# ---------------------------------------------------------------- encoding

def _value(d: dict, key: str, default):
    value = d.get(key)
    return default if value is None else value


def _list(d: dict, key: str) -> list:
    items = d.get(key)
    return [] if items is None else list(items)


def _floats(values, n: int, what: str, default=None) -> list:
    if values is None:
        return list(default) if default is not None else [0.0] * n
    values = list(values)
    if len(values) != n:
        raise NatNetError(f"{what} must have {n} numbers, got {len(values)}")
    return values


def _name_list(names: list, what: str) -> bytes:
    return I32.pack(len(names)) + b"".join(cstring(n, what) for n in names)


def _encode_rigid_body(rb: dict, lay: Layout) -> bytes:
    name = _value(rb, "name", "")
    out = [cstring(name, "rigid body name"),
           RB_IDS_OFFSET.pack(_value(rb, "id", 0), _value(rb, "parent_id", -1),
                              *_floats(rb.get("offset"), 3, "offset"))]
    if lay.rigid_body_description_quaternion:
        out.append(QUAT.pack(*_floats(rb.get("orientation_offset"), 4, "orientation_offset",
                                      (0.0, 0.0, 0.0, 1.0))))
    if lay.rigid_body_description_markers:
        markers = _list(rb, "markers")
        out.append(I32.pack(len(markers)))
        out += [VEC3.pack(*_floats(m.get("position"), 3, "marker position")) for m in markers]
        out.append(struct.pack(f"<{len(markers)}i", *(_value(m, "active_label", 0) for m in markers)))
        if lay.rigid_body_description_names:
            out += [cstring(_value(m, "name", ""), "rigid body marker name") for m in markers]
    return b"".join(out)


def _encode_body(d: dict, lay: Layout) -> tuple[int, bytes]:
    kind = d.get("type")
    if kind == "unknown":
        if not lay.description_sizes:
            raise NatNetError("descriptions of unknown type need NatNet 4.1+ (the size field)")
        return int(d["type_id"]), hex_bytes(d.get("payload"), "payload")
    if kind not in TYPE_IDS:
        raise NatNetError(f"unknown description type {kind!r} (one of {', '.join(TYPE_IDS)}, "
                          f"or 'unknown' with type_id and payload)")
    type_id = TYPE_IDS[kind]
    if type_id in (3, 4, 5) and not lay.device_descriptions or type_id == 6 and not lay.asset_descriptions:
        raise NatNetError(f"{kind} descriptions do not exist in NatNet {lay.version[0]}.{lay.version[1]}")
    if kind == "marker_set":
        body = cstring(_value(d, "name", ""), "marker set name") + _name_list(_list(d, "markers"), "marker name")
    elif kind == "rigid_body":
        body = _encode_rigid_body(d, lay)
    elif kind == "skeleton":
        bones = _list(d, "bones")
        body = (cstring(_value(d, "name", ""), "skeleton name")
                + struct.pack("<ii", _value(d, "id", 0), len(bones))
                + b"".join(_encode_rigid_body(b, lay) for b in bones))
    elif kind == "force_plate":
        matrix = _list(d, "calibration_matrix") or [[0.0] * 12] * 12
        corners = _list(d, "corners") or [[0.0] * 3] * 4
        if len(matrix) != 12 or len(corners) != 4:
            raise NatNetError("calibration_matrix must be 12x12 and corners 4x3")
        geometry = [_value(d, "width", 0.0), _value(d, "length", 0.0),
                    *_floats(d.get("origin"), 3, "origin")]
        geometry += [v for row in matrix for v in _floats(row, 12, "calibration_matrix row")]
        geometry += [v for c in corners for v in _floats(c, 3, "corner")]
        body = (I32.pack(_value(d, "id", 0)) + cstring(_value(d, "serial_number", ""), "serial number")
                + FORCE_PLATE_GEOMETRY.pack(*geometry)
                + struct.pack("<ii", _value(d, "plate_type", 0), _value(d, "channel_data_type", 0))
                + _name_list(_list(d, "channels"), "channel name"))
    elif kind == "device":
        body = (I32.pack(_value(d, "id", 0)) + cstring(_value(d, "name", ""), "device name")
                + cstring(_value(d, "serial_number", ""), "serial number")
                + struct.pack("<ii", _value(d, "device_type", 0), _value(d, "channel_data_type", 0))
                + _name_list(_list(d, "channels"), "channel name"))
    elif kind == "camera":
        body = (cstring(_value(d, "name", ""), "camera name")
                + VEC3.pack(*_floats(d.get("position"), 3, "position"))
                + QUAT.pack(*_floats(d.get("orientation"), 4, "orientation", (0.0, 0.0, 0.0, 1.0))))
    else:  # asset
        bodies, markers = _list(d, "rigid_bodies"), _list(d, "markers")
        out = [cstring(_value(d, "name", ""), "asset name"),
               THREE_INTS.pack(_value(d, "asset_type", 0), _value(d, "id", 0), len(bodies))]
        out += [_encode_rigid_body(b, lay) for b in bodies]
        out.append(I32.pack(len(markers)))
        for m in markers:
            out.append(cstring(_value(m, "name", ""), "asset marker name"))
            out.append(ASSET_MARKER.pack(_value(m, "id", 0), *_floats(m.get("position"), 3, "position"),
                                         _value(m, "size", 0.0), _value(m, "params", 0)))
        body = b"".join(out)
    return type_id, body


def encode_modeldef(msg: dict, lay: Layout) -> bytes:
    descriptions = msg.get("descriptions") or []
    out = [I32.pack(len(descriptions))]
    for i, d in enumerate(descriptions):
        try:
            if not isinstance(d, dict):
                raise NatNetError(f"must be a dict, got {type(d).__name__}")
            type_id, body = _encode_body(d, lay)
            out.append(I32.pack(type_id))
            if lay.description_sizes:
                out.append(I32.pack(_value(d, "size_in_bytes", len(body))))
            out.append(body)
        except NatNetError as error:
            raise NatNetError(f"descriptions[{i}]: {error}") from None
        except _ENCODE_ERRORS as error:
            raise NatNetError(f"descriptions[{i}] ({d.get('type')}): {error}") from None
    return b"".join(out)

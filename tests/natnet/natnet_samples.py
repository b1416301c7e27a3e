"""Shared test data for the NatNet codec tests: fixture paths and encoder-made messages."""
from __future__ import annotations

import random
import struct
from pathlib import Path

from pbdcell.natnet.versions import layout

FIXTURES = Path(__file__).resolve().parents[2].parent / "shared" / "fixtures" / "natnet"
MOTIVE_21 = FIXTURES / "motive-2.1-natnet-3.0"
ALL_VERSIONS = [(2, 5), (2, 6), (2, 7), (2, 9), (2, 11), (3, 0), (3, 1), (4, 0), (4, 1), (4, 2)]


def f32(x: float) -> float:
    """x rounded to the nearest float32, so it survives the wire unchanged."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _vec(rng: random.Random, n: int, scale: float = 2.0) -> list[float]:
    return [f32(rng.uniform(-scale, scale)) for _ in range(n)]


def _rigid_body(rng, lay, id_, n_markers=3):
    rb = {"id": id_, "position": _vec(rng, 3), "orientation": _vec(rng, 4, 1.0),
          "mean_error": f32(rng.uniform(0, 1e-3))}
    if lay.rigid_body_params:
        rb["tracking_valid"] = rng.random() < 0.8
    if lay.rigid_body_markers:
        rb["markers"] = [_vec(rng, 3) for _ in range(n_markers)]
        rb["marker_ids"] = [rng.randrange(1, 1000) for _ in range(n_markers)]
        rb["marker_sizes"] = [f32(rng.uniform(0.01, 0.03)) for _ in range(n_markers)]
    return rb


def _marker(rng, lay, residual: bool):
    m = {"model_id": rng.randrange(0, 50), "marker_id": rng.randrange(1, 60000),
         "position": _vec(rng, 3), "size": f32(rng.uniform(0.01, 0.03))}
    if lay.labeled_marker_params:
        m["params"] = rng.choice([0x02, 0x0A, 0x12, 0x0B, 0x04 | 0x08, 0x22])
    if residual:
        m["residual"] = f32(rng.uniform(0, 1e-3))
    return m


def rich_frame(version, seed: int = 1, n_bodies: int = 3, n_markers: int = 5,
               rb_markers: int = 3, force_plates: bool = True) -> dict:
    """A frame with every section the version has, populated (input form: a partial dict)."""
    lay = layout(version)
    rng = random.Random(seed)
    frame = {
        "message": "FRAMEOFDATA", "frame": rng.randrange(1, 1 << 30),
        "marker_sets": [{"name": name, "markers": [_vec(rng, 3) for _ in range(3)]}
                        for name in ("Pointer", "all")],
        "unlabeled_markers": [_vec(rng, 3) for _ in range(2)],
        "rigid_bodies": [_rigid_body(rng, lay, i + 1, rb_markers) for i in range(n_bodies)],
        "skeletons": [{"id": 4, "rigid_bodies": [_rigid_body(rng, lay, (4 << 16) | b, 2)
                                                 for b in range(1, 3)]}],
        "labeled_markers": [_marker(rng, lay, lay.labeled_marker_residual) for _ in range(n_markers)],
        "timecode": rng.randrange(0, 1 << 32), "timecode_subframe": rng.randrange(0, 100),
    }
    if lay.latency:
        frame["latency"] = f32(rng.uniform(0, 1e4))
    if lay.timestamp:
        frame["timestamp"] = rng.uniform(0, 1e5) if lay.timestamp == "d" else f32(rng.uniform(0, 1e4))
    if lay.frame_params:
        frame["recording"] = True
        frame["tracked_models_changed"] = False
    if lay.camera_timestamps:
        base = rng.randrange(1 << 40)
        frame.update(camera_mid_exposure=base, camera_data_received=base + 50000,
                     transmit_timestamp=base + 53000)
    if lay.precision_timestamp:
        frame.update(precision_timestamp_secs=1_700_000_000, precision_timestamp_fraction=123456)
    if lay.assets:
        frame["assets"] = [{"id": 9, "rigid_bodies": [
            {"id": 1, "position": _vec(rng, 3), "orientation": _vec(rng, 4, 1.0),
             "mean_error": f32(0.0005), "tracking_valid": True}],
            "markers": [_marker(rng, lay, True) for _ in range(2)]}]
    if lay.force_plates and force_plates:
        frame["force_plates"] = [{"id": 1, "channels": [_vec(rng, 4, 100.0) for _ in range(3)]}]
    if lay.devices:
        frame["devices"] = [{"id": 2, "channels": [_vec(rng, 2, 5.0)]}]
    return frame


def large_29_frame(seed: int = 7, with_marker_sets: bool = True) -> dict:
    """The benchmark's large 2.9 frame: 40 rigid bodies with 4 markers each, 160 labeled markers.

    With marker sets it is what Motive 1.9 streams for such a scene (one set per rigid
    body plus "all", as in the real 2.9 capture); without, the bare minimum of the brief.
    """
    frame = rich_frame((2, 9), seed, n_bodies=40, n_markers=0, rb_markers=4, force_plates=False)
    bodies = frame["rigid_bodies"]
    frame["skeletons"] = []
    frame["unlabeled_markers"] = []
    frame["labeled_markers"] = [
        {"model_id": rb["id"], "marker_id": k + 1, "position": p, "size": rb["marker_sizes"][k],
         "params": 0x02 | 0x04} for rb in bodies for k, p in enumerate(rb["markers"])]
    frame["marker_sets"] = ([{"name": f"Rigid Body {rb['id']}", "markers": rb["markers"]} for rb in bodies]
                            + [{"name": "all", "markers": [p for rb in bodies for p in rb["markers"]]}]
                            if with_marker_sets else [])
    return frame


def rich_modeldef(version, seed: int = 2) -> dict:
    """A model definition with every description type the version has."""
    lay = layout(version)
    rng = random.Random(seed)

    def rigid_body(name, id_):
        rb = {"name": name, "id": id_, "parent_id": -1, "offset": _vec(rng, 3, 0.1)}
        if lay.rigid_body_description_quaternion:
            rb["orientation_offset"] = _vec(rng, 4, 1.0)
        if lay.rigid_body_description_markers:
            rb["markers"] = [{"position": _vec(rng, 3, 0.1), "active_label": i,
                              **({"name": f"{name}_{i}"} if lay.rigid_body_description_names else {})}
                             for i in range(4)]
        return rb

    descriptions = [
        {"type": "marker_set", "name": "Pointer", "markers": ["M1", "M2", "M3", "Tip"]},
        {"type": "rigid_body", **rigid_body("Pointer", 1)},
        {"type": "skeleton", "name": "Worker", "id": 3,
         "bones": [rigid_body("Hip", 1), rigid_body("Chest", 2)]},
    ]
    if lay.device_descriptions:
        descriptions += [
            {"type": "force_plate", "id": 1, "serial_number": "FP-001", "width": f32(0.6),
             "length": f32(0.4), "origin": _vec(rng, 3),
             "calibration_matrix": [_vec(rng, 12) for _ in range(12)],
             "corners": [_vec(rng, 3) for _ in range(4)], "plate_type": 2,
             "channel_data_type": 1, "channels": ["Fx", "Fy", "Fz"]},
            {"type": "device", "id": 2, "name": "NI-DAQ", "serial_number": "D1", "device_type": 1,
             "channel_data_type": 0, "channels": ["ai0", "ai1"]},
            {"type": "camera", "name": "Trio", "position": _vec(rng, 3), "orientation": _vec(rng, 4, 1.0)},
        ]
    if lay.asset_descriptions:
        descriptions.append({"type": "asset", "name": "Glove", "asset_type": 1, "id": 7,
                             "rigid_bodies": [rigid_body("Palm", 1)],
                             "markers": [{"name": "G1", "id": 1, "position": _vec(rng, 3),
                                          "size": f32(0.012), "params": 3}]})
    return {"message": "MODELDEF", "descriptions": descriptions}


def assert_subset(given, decoded, path="message"):
    """Every value given to the encoder comes back from the decoder."""
    if isinstance(given, dict):
        assert isinstance(decoded, dict), path
        for key, value in given.items():
            assert key in decoded, f"{path}.{key} missing"
            assert_subset(value, decoded[key], f"{path}.{key}")
    elif isinstance(given, (list, tuple)):
        assert isinstance(decoded, list) and len(decoded) == len(given), path
        for i, (g, d) in enumerate(zip(given, decoded)):
            assert_subset(g, d, f"{path}[{i}]")
    else:
        assert given == decoded, f"{path}: {given!r} != {decoded!r}"

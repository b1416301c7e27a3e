"""From decoded NatNet frames to the bus's mocap frame messages (metres to mm)."""
from __future__ import annotations

from pbdcell.bus.contract import MOCAP_FRAME

# Labeled-marker params bit 0: occluded; its position is stale and must not be used.
OCCLUDED = 0x01


def frame_markers_mm(frame: dict) -> tuple[list[list[float]], list[int]]:
    """Every marker position of a frame once, in mm, with its NatNet id (0 when it has none).

    NatNet >= 2.3 lists every marker of the point cloud among the labeled markers
    (unlabeled ones with model id 0), so those are used when present, minus occluded
    ones; older streams only have the legacy unlabeled list and the marker sets.
    """
    labeled = frame.get("labeled_markers") or []
    if labeled:
        visible = [m for m in labeled if not ((m.get("params") or 0) & OCCLUDED)]
        return [_mm(m["position"]) for m in visible], [int(m["id"]) for m in visible]
    points = [_mm(p) for p in frame.get("unlabeled_markers") or []]
    if not points:
        for marker_set in frame.get("marker_sets") or []:
            if marker_set.get("name") != "all":
                points += [_mm(p) for p in marker_set["markers"]]
    return points, [0] * len(points)


def system_latency_s(frame: dict, clock_frequency_hz: float | None) -> float | None:
    """Camera mid-exposure to transmit, from NatNet >= 3.0 timestamps; None where unknown (USB cameras send 0)."""
    mid, transmit = frame.get("camera_mid_exposure"), frame.get("transmit_timestamp")
    if not clock_frequency_hz or not mid or not transmit or transmit < mid:
        return None
    return (transmit - mid) / clock_frequency_hz


def rigid_bodies_mm(frame: dict) -> list[dict]:
    return [{
        "id": int(body["id"]),
        "position_mm": _mm(body["position"]),
        "orientation_xyzw": [float(q) for q in body["orientation"]],
        "mean_error_mm": float(body.get("mean_error") or 0.0) * 1000.0,
        "tracking_valid": bool(body.get("tracking_valid", True)),
    } for body in frame.get("rigid_bodies") or []]


def mocap_frame_message(frame: dict, *, seq: int, source: str, receive_time_ns: int,
                        clock_frequency_hz: float | None = None) -> dict:
    markers, ids = frame_markers_mm(frame)
    return MOCAP_FRAME.build(
        seq=seq,
        frame=int(frame["frame"]),
        source=source,
        mocap_timestamp_s=frame.get("timestamp"),
        receive_time_ns=receive_time_ns,
        latency_s=system_latency_s(frame, clock_frequency_hz),
        markers_mm=markers,
        marker_ids=ids,
        rigid_bodies=rigid_bodies_mm(frame),
    )


def _mm(position_m) -> list[float]:
    return [float(position_m[0]) * 1000.0, float(position_m[1]) * 1000.0, float(position_m[2]) * 1000.0]

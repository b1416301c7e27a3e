"""tracker: fit the pointer model to every mocap frame and publish the tip pose.

Method `markers` finds the pointer's three markers among all markers of the frame
(robust to ghosts and other objects); method `rigid_body` takes a Motive rigid body
whose pivot is the tip (or sits at a known offset from it). Frames where the model
does not fit are counted by reason on `tracker_status`, never published as tips.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from pbdcell.bus.config import (ConfigError, NonNegativeInt, ServiceSettings, Text, add_setting_flags,
                                load_bus_config, settings_from_args)
from pbdcell.bus.contract import TIP_POSE, TOPICS, TRACKER_STATUS
from pbdcell.bus.packed import unpack_vec3
from pbdcell.bus.recent import RecentWindow
from pbdcell.bus.service import running
from pbdcell.errors import PbdError
from pbdcell.geometry import quat_xyzw_from_matrix
from pbdcell.tracking import default_pointer_model, load_pointer_model, tip_from_rigid_body, track_fit


class TrackerSettings(ServiceSettings):
    pointer_model: Text = Field("", description="a pointer model JSON file; empty = the built-in pointer")
    method: Literal["markers", "rigid_body"] = Field("markers", description="how the tip is found")
    rigid_body_id: NonNegativeInt = Field(1, description="rigid_body method: Motive's rigid body id")
    tolerance_mm: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = Field(
        1.0, description="pair-distance tolerance when labelling markers, mm (about 4 sigma)")


def rejection_kind(reason: str) -> str:
    """A countable category for a rejection reason (the reason itself carries numbers)."""
    for fragment, kind in (("visible", "too_few_markers"), ("match", "no_match"), ("residual", "residual")):
        if fragment in reason:
            return kind
    return "other"


class Tracker:
    def __init__(self, settings: TrackerSettings) -> None:
        self.settings = settings
        self.model = (load_pointer_model(json.loads(Path(settings.pointer_model).read_text()))
                      if settings.pointer_model else default_pointer_model())
        self.seq = 0
        self.frames = 0
        self.rejected: Counter = Counter()
        self._published = RecentWindow(1.0)

    def tip_message(self, frame: dict) -> dict | None:
        self.frames += 1
        if self.settings.method == "rigid_body":
            pose = self._rigid_body_pose(frame)
        else:
            pose = self._marker_pose(frame)
        if pose is None:
            return None
        tip, orientation, residual, quality = pose
        message = TIP_POSE.build(
            seq=self.seq, frame=frame["frame"], mocap_timestamp_s=frame["mocap_timestamp_s"],
            receive_time_ns=frame["receive_time_ns"], tip_mm=tip, orientation_xyzw=orientation,
            residual_mm=residual, quality=quality, method=self.settings.method)
        self.seq += 1
        self._published.add()
        return message

    def _marker_pose(self, frame: dict):
        # the frame's packed markers as an (N, 3) view; track_fit answers in plain lists, what the message carries
        markers = unpack_vec3(frame["markers_mm"])
        result = track_fit(self.model, markers, tolerance_mm=self.settings.tolerance_mm)
        if not result.ok:
            self.rejected[rejection_kind(result.reason)] += 1
            return None
        return result.tip_mm, quat_xyzw_from_matrix(result.R_mocap_from_pointer), result.residual_rms_mm, result.quality

    def _rigid_body_pose(self, frame: dict):
        body = next((b for b in frame["rigid_bodies"] if b["id"] == self.settings.rigid_body_id), None)
        if body is None or not body["tracking_valid"]:
            self.rejected["rigid_body_not_tracked"] += 1
            return None
        tip = tip_from_rigid_body(body["position_mm"], body["orientation_xyzw"])
        return [float(v) for v in tip], body["orientation_xyzw"], body["mean_error_mm"], 1.0

    def status(self) -> dict:
        rate = float(len(self._published.values()))
        return TRACKER_STATUS.build(model=self.model.name, frames=self.frames, tips=self.seq,
                                    rejected=dict(self.rejected), rate_hz=rate)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell tracker", description=__doc__)
    add_setting_flags(parser, TrackerSettings)
    args = vars(parser.parse_args(argv))
    try:
        settings = settings_from_args(TrackerSettings, "tracker", args)
        bus = load_bus_config()
    except ConfigError as error:
        print(f"pbdcell tracker: {error}", file=sys.stderr)
        return 2
    try:
        tracker = Tracker(settings)
    except RecursionError:
        print(f"pbdcell tracker: pointer model {settings.pointer_model}: JSON nested too deeply", file=sys.stderr)
        return 2
    except (ValueError, TypeError, KeyError, OSError, PbdError) as error:
        print(f"pbdcell tracker: pointer model {settings.pointer_model}: {getattr(error, 'strerror', None) or error}",
              file=sys.stderr)
        return 2
    with running("tracker", bus) as svc:
        svc.log.info("pointer model", name=tracker.model.name, method=settings.method)
        tips = svc.publisher(TOPICS["tip_pose"])
        status = svc.publisher(TOPICS["tracker_status"], reliable=False)

        def on_frame(frame: dict) -> None:
            message = tracker.tip_message(frame)
            if message is not None:
                tips.send(message, built=True)

        # Inline, on Zenoh's network thread: tracking is fast, and a hand-off to another thread
        # (ours, or the binding's) would cost more than it does; nothing else here is busy.
        svc.subscribe(TOPICS["mocap_frames"], on_frame, inline=True, network_thread=True)
        svc.every(1.0, lambda: status.send(tracker.status()))
        svc.wait()
    return 0

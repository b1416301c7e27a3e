"""Why the tip path is slower in the running cell than in a loop: each stage of one frame's chain
(NatNet decode, frame message, encode, decode, fit, tip message, encode), in one process, with
nothing between frames, with 8.3 ms of sleep between frames (120 Hz, as the services run), and with
8.3 ms of a busy Python loop between frames (the CPU never idles, other code runs). Each frame is a
real encoded datagram of the simulated Motive; the code is the services' own. Prints p50 / p90 per
stage in microseconds; asserts nothing.
Run: .venv/bin/python bench/frame_chain_cold.py [frames (300)]
"""
import sys
import time

import numpy as np

from pbdcell import natnet
from pbdcell.bus.contract import MOCAP_FRAME, TIP_POSE
from pbdcell.bus.packed import unpack_vec3
from pbdcell.geometry import quat_xyzw_from_matrix
from pbdcell.mocap import mocap_frame_message
from pbdcell.natnet.versions import NEWEST_KNOWN
from pbdcell.simulation import playback
from pbdcell.tracking import default_pointer_model, track_fit

STAGES = ("natnet decode", "frame message", "frame encode", "frame decode", "unpack markers", "fit",
          "tip message", "tip encode")
PERIOD_S = 1 / 120


def datagrams(count: int) -> list[bytes]:
    out = []
    for frame, _truth in playback.frames("demo", rate_hz=120.0, seed=0):
        if frame is not None and len(out) < count:
            out.append(natnet.encode(frame, NEWEST_KNOWN))
        if len(out) == count:
            return out
    return out


def one_frame(model, data: bytes, seq: int) -> list[int] | None:
    """ns per stage, or None where the model did not fit (not timed)."""
    t = [time.perf_counter_ns()]
    frame = natnet.decode(data, NEWEST_KNOWN, arrays=True)
    t.append(time.perf_counter_ns())
    message = mocap_frame_message(frame, seq=seq, source="natnet", receive_time_ns=time.time_ns())
    t.append(time.perf_counter_ns())
    payload = MOCAP_FRAME.encode(message, checked=True)
    t.append(time.perf_counter_ns())
    got = MOCAP_FRAME.decode(payload)
    t.append(time.perf_counter_ns())
    markers = unpack_vec3(got["markers_mm"])
    t.append(time.perf_counter_ns())
    fit = track_fit(model, markers, tolerance_mm=1.0)
    t.append(time.perf_counter_ns())
    if not fit.ok:
        return None
    tip = TIP_POSE.build(seq=seq, frame=got["frame"], mocap_timestamp_s=got["mocap_timestamp_s"],
                         receive_time_ns=got["receive_time_ns"], tip_mm=fit.tip_mm,
                         orientation_xyzw=quat_xyzw_from_matrix(fit.R_mocap_from_pointer),
                         residual_mm=fit.residual_rms_mm, quality=fit.quality, method="markers")
    t.append(time.perf_counter_ns())
    TIP_POSE.encode(tip, checked=True)
    t.append(time.perf_counter_ns())
    return list(np.diff(t))


def spin() -> None:
    end = time.perf_counter() + PERIOD_S
    while time.perf_counter() < end:
        pass


def main(count: int = 300) -> None:
    model, frames = default_pointer_model(), datagrams(count)
    print(f"{len(frames)} frames of the simulated Motive's demo; p50 / p90 per stage (us)")
    cases = (("back to back", lambda: None), ("8.3 ms asleep between", lambda: time.sleep(PERIOD_S)),
             ("8.3 ms busy between", spin))
    print("| stage | " + " | ".join(name for name, _ in cases) + " |\n|---|" + "---|" * len(cases))
    columns = []
    for _name, between in cases:
        rows = []
        for seq, data in enumerate(frames):
            between()
            row = one_frame(model, data, seq)
            if row is not None and seq >= 20:  # the first frames warm the process up
                rows.append(row)
        columns.append(np.array(rows) / 1e3)
    for k, stage in enumerate((*STAGES, "whole chain")):
        cells = []
        for us in columns:
            values = us.sum(axis=1) if stage == "whole chain" else us[:, k]
            cells.append(f"{np.median(values):.1f} / {np.percentile(values, 90):.1f}")
        print(f"| {stage} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))

"""A seam's stretches where the tip ball has lifted out of the joint, and the path across them.

An operator tracing a joint presses the ball into it, but now and then the ball rides up
out of it for a fraction of a second (docs/simulation.md, `operator.lift_off`). Out of a
V-channel or a fillet it also moves across, so the smoothed path, and the program, bend
towards the flank: on the simulated paper cell these bursts make the form error's maximum.

- *Found by height* (`lifted_samples`): seated, the ball's height follows the work slowly
  (flatness, a slanted seam); a lift-off is a bump above that. The seat is the running median
  height over `SEAT_WINDOW_S`; a stretch is where the height (averaged over 0.1 s) stands
  above it by half the threshold, and somewhere by the whole of it.
- *Bridged* (`bridge`): the stretch's samples are left out of the smoothing, and the smoothed
  path across it is the cubic that leaves the path where the ball rose, with the path's
  direction and speed there, and meets it where the ball is back: the hand kept drawing the
  seam meanwhile. (Left to the smoothing's own bridge, a polynomial through the samples
  around a gap of a second can swing millimetres off.)
- *Checked* (`implausible`): a ball lifted by h is at most about h across the joint; a bridge
  farther across than that from its lifted samples is not the seam (a corner inside the
  stretch, a bridge on a bad direction), and the stretch keeps its samples.

`smoothed_without_lift_offs` is the planner's whole step; it says in warnings what it could
not bridge.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.ndimage import binary_dilation, find_objects, label, median_filter, uniform_filter1d

from pbdcell.planning.smoothing import Track, smoothed_positions

SEAT_WINDOW_S = 4.0
# Heights are compared after a running mean over this long: a lift-off lasts a tenth of a
# second or more, the white noise is cut by the square root of the samples averaged.
HEIGHT_WINDOW_S = 0.1
# Never closer to the seat than this many sigmas of the tip's white noise in height: a
# noisy bar must not lose seated samples.
NOISE_SIGMAS = 4.0
# A stretch ends where the averaged height is back within half the threshold of the seat
# (and never closer than this many sigmas of its noise, or this close: noiseless heights need
# a floor). Lower, a mild wander of a tenth of a millimetre joins a burst into a second-long
# stretch, whose bridge is worse than the samples it replaces.
SHOULDER_SHARE, SHOULDER_SIGMAS, SHOULDER_MIN_MM = 0.5, 2.0, 0.05


def lifted_samples(z_mm: np.ndarray, measured: np.ndarray, dt_s: float, lift_off_mm: float,
                   noise_sigma_z_mm: float = 0.0, max_run_s: float = np.inf) -> tuple[np.ndarray, list[float]]:
    """(mask, kept) for one seam's heights `z_mm` (user frame) on a uniform grid of step `dt_s`:
    the stretches where the ball is out of the joint (measured samples more than
    max(lift_off_mm, NOISE_SIGMAS x noise) above the seat, with their shoulders, and the grid
    points without a measurement among them), and the durations (s) of the stretches longer
    than `max_run_s`, left out of the mask."""
    z = np.asarray(z_mm, dtype=float)
    use = np.asarray(measured, dtype=bool) & np.isfinite(z)
    lifted = np.zeros(len(z), dtype=bool)
    if use.sum() < 3:
        return lifted, []
    # The seat from the measured heights only (bridged grid points are interpolations).
    heights = z[use]
    window = max(3, int(round(SEAT_WINDOW_S / dt_s)) | 1)
    seat = median_filter(heights, size=window, mode="nearest")
    averaged = max(1, int(round(HEIGHT_WINDOW_S / dt_s)))
    excess = uniform_filter1d(heights, averaged, mode="nearest") - seat
    noise = noise_sigma_z_mm / np.sqrt(averaged)
    threshold = max(lift_off_mm, NOISE_SIGMAS * noise)
    # A stretch out of the joint runs from where the ball starts to rise to where it is back:
    # all of it above the seat by half the threshold, some of it by the whole. Its shoulders
    # are off the seam too (across it by as much as they are up), and a bridge leaving from
    # them would carry their offset and slope into the gap; the running mean spreads each
    # edge by half its window, so that much more goes too.
    rising, _ = label(excess > max(SHOULDER_SHARE * threshold, SHOULDER_SIGMAS * noise, SHOULDER_MIN_MM))
    up = np.unique(rising[(excess > threshold) & (rising > 0)])
    if len(up):
        lifted[use] = binary_dilation(np.isin(rising, up), iterations=averaged // 2 + 1)
    # What a bridge has to span: the lifted samples, the grid points without a measurement
    # next to them, and the few seated-looking samples between two of them (the ball does
    # not seat for a few samples in the middle of a lift-off).
    stretches, _ = label(_holes_filled(lifted | ~use, averaged))
    lifted = np.isin(stretches, stretches[lifted]) & (stretches > 0)
    kept = []
    runs, _ = label(lifted)
    for stretch in find_objects(runs):
        duration_s = (stretch[0].stop - stretch[0].start) * dt_s
        if duration_s > max_run_s:
            lifted[stretch] = False
            kept.append(duration_s)
    return lifted, kept


def _holes_filled(mask: np.ndarray, shortest: int) -> np.ndarray:
    """`mask` with its runs of False shorter than `shortest` between two runs of True set."""
    filled = mask.copy()
    holes, _ = label(~mask)
    for hole in find_objects(holes):
        start, stop = hole[0].start, hole[0].stop
        if start > 0 and stop < len(mask) and stop - start < shortest:
            filled[start:stop] = True
    return filled


def bridge(path_mm: np.ndarray, lifted: np.ndarray, slope_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """((M, 3), (M,) bool): smoothed positions on a uniform grid with each stretch of `lifted`
    replaced by the cubic Hermite curve from the sample before it to the sample after it, with the
    path's own velocity at both (a second-order one-sided difference over up to 2 x
    `slope_samples` outside the stretch: exact on a parabola, so an arc's direction does not
    lag); and the stretches left as they were, with no clean path on one side to leave from."""
    out = np.array(path_mm, dtype=float)
    unbridged = np.zeros(len(out), dtype=bool)
    clean = ~np.asarray(lifted, dtype=bool) & np.all(np.isfinite(out), axis=1)
    runs, _ = label(lifted)
    for stretch in find_objects(runs):
        first, last = stretch[0].start, stretch[0].stop - 1
        before, after = first - 1, last + 1
        needed = 2 * slope_samples + 1
        room = min(_clean_run(clean, before, -1, needed), _clean_run(clean, after, +1, needed))
        k = min(slope_samples, (room - 1) // 2)
        if k < 1:
            unbridged[first:last + 1] = True
            continue
        span = after - before
        p0, p1 = out[before], out[after]
        v0 = (3 * out[before] - 4 * out[before - k] + out[before - 2 * k]) * span / (2 * k)
        v1 = (-3 * out[after] + 4 * out[after + k] - out[after + 2 * k]) * span / (2 * k)
        u = (np.arange(first, last + 1) - before)[:, None] / span
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        out[first:last + 1] = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
    return out, unbridged


def _clean_run(clean: np.ndarray, start: int, step: int, limit: int) -> int:
    """How many samples from `start` on, going by `step`, are clean, up to `limit` (0 when start is
    off the grid)."""
    n = 0
    while n < limit and 0 <= start < len(clean) and clean[start]:
        n += 1
        start += step
    return n


# A ball lifted by h out of a joint whose flanks are at most 45 deg from the vertical is at most
# h across it: a bridge farther across from its lifted samples than that (plus the margins) is
# not the seam. So a corner is recognised only where the bridge cuts it by more than the ball's
# height: a lift-off climbing a flank looks just like a smaller cut.
ACROSS_PER_HEIGHT = 1.0
IMPLAUSIBLE_SHARE = 0.25
# A cubic across a stretch of a smooth seam stays within about a per cent of the stretch's
# length of it (the S seam's arcs, traced at up to 80 mm/s); one across a corner misses it by
# a tenth or more.
BRIDGE_SHARE = 0.03


def implausible(raw_mm: np.ndarray, bridged_mm: np.ndarray, lifted: np.ndarray, measured: np.ndarray,
                margin_mm: float) -> np.ndarray:
    """(M,) bool: the stretches of `lifted` whose bridge passes farther across from their measured
    samples (the grid's positions, `raw_mm`) than those are above it, times ACROSS_PER_HEIGHT,
    plus `margin_mm` and BRIDGE_SHARE of the stretch's chord: at a quarter of them or more (a
    single noisy sample proves nothing; a corner the bridge cuts puts a whole part of the
    stretch off it)."""
    up = raw_mm[:, 2] - bridged_mm[:, 2]
    across = np.linalg.norm(raw_mm[:, :2] - bridged_mm[:, :2], axis=1)
    wrong = np.zeros(len(lifted), dtype=bool)
    runs, _ = label(lifted)
    for stretch in find_objects(runs):
        first, stop = stretch[0].start, stretch[0].stop
        ends = bridged_mm[[max(first - 1, 0), min(stop, len(lifted) - 1)]]
        allowed = margin_mm + BRIDGE_SHARE * float(np.linalg.norm(ends[1, :2] - ends[0, :2]))
        seen = measured[stretch] & lifted[stretch]
        with np.errstate(invalid="ignore"):
            off = across[stretch] > ACROSS_PER_HEIGHT * np.maximum(up[stretch], 0.0) + allowed
        if seen.any() and off[seen].mean() >= IMPLAUSIBLE_SHARE:
            wrong[stretch] = lifted[stretch]
    return wrong


# A seam with more of its time out of the joint than this gets a warning: the path bridges
# long stretches, and the operator should know.
LIFTED_SHARE_WARNING = 0.25
# The longest stretch out of the joint bridged: two seconds are 20-60 mm of seam at the speeds
# operators trace, where a cubic still follows arcs of tens of millimetres; longer ones stay
# in the path, with a warning.
MAX_BRIDGE_S = 2.0
BRIDGE_SLOPE_S = 0.2  # the path's direction where a bridge leaves it, over up to twice this long
# `implausible`: how far across a bridge may pass beyond what the ball's height explains, in
# the tip's white noise across, and never less than half a millimetre.
BRIDGE_MARGIN_SIGMAS, BRIDGE_MARGIN_MM = 4.0, 0.5


def smoothed_without_lift_offs(part: Track, seam: np.ndarray, lift_off_mm: float, noise_mm: np.ndarray,
                               window_s: float, preserve_corners: bool, where: str, warnings: list[str]) -> np.ndarray:
    """(M, 3) the smoothed positions (smoothing.smoothed_positions) of one seam's part of the track,
    its lift-offs (`lifted_samples` within the grid points `seam`) bridged. A stretch with no clean
    path to leave from on one side, or whose lifted samples cannot have come from its bridge
    (`implausible`), keeps its samples, as if nothing had been lifted there. What the operator
    should know goes to `warnings`, each starting with `where`."""
    lifted = np.zeros(len(part.t_s), dtype=bool)
    lifted[seam], kept = lifted_samples(part.p_mm[seam, 2], part.measured[seam], part.dt_s, lift_off_mm,
                                        float(noise_mm[2]), max_run_s=MAX_BRIDGE_S)
    if kept:
        warnings.append(f"{where}: the ball was out of the joint (more than {lift_off_mm} mm above its seat) for "
                        f"{max(kept):.2f} s at a stretch, longer than the {MAX_BRIDGE_S} s the path bridges: "
                        f"kept in the path; trace it again pressing into the joint")
    share = lifted.sum() / max(int(part.measured[seam].sum()), 1)
    if share > LIFTED_SHARE_WARNING:
        warnings.append(f"{where}: the ball was out of the joint for {lifted.sum() * part.dt_s:.1f} s, "
                        f"{100 * share:.0f} % of the seam; the path bridges those stretches")
    def smoothed_without(out_of_joint: np.ndarray) -> np.ndarray:
        return smoothed_positions(replace(part, measured=part.measured & ~out_of_joint), window_s,
                                  preserve_corners=preserve_corners)

    smooth = smoothed_without(lifted)
    if not lifted.any():
        return smooth
    slope = int(round(BRIDGE_SLOPE_S / part.dt_s))
    bridged, unbridged = bridge(smooth, lifted, slope)
    margin = max(BRIDGE_MARGIN_SIGMAS * float(np.linalg.norm(noise_mm[:2])), BRIDGE_MARGIN_MM)
    wrong = implausible(part.p_mm, bridged, lifted & ~unbridged, part.measured, margin)
    if wrong.any():
        warnings.append(f"{where}: the ball was out of the joint where the seam turns, too far across for a "
                        f"bridge: those samples are kept in the path")
    wrong |= unbridged
    if not wrong.any():
        return bridged
    lifted &= ~wrong
    return bridge(smoothed_without(lifted), lifted, slope)[0]

"""The tip stream on a uniform time grid, and its smoothed path.

Mocap frames arrive at a nearly fixed rate with dropped or occluded frames in between.
Everything downstream wants a uniform grid, so the valid samples are interpolated onto
one (linearly) and every grid point remembers whether a real measurement is behind it.
Gaps longer than `max_gap_s` are not bridged: grid points inside them belong to no run
(`run == -1`) and nothing is smoothed across them.

Smoothing is a median filter (outliers away) followed by a Savitzky-Golay filter in time
that fits only measured samples (`local_polynomial`): the hand moves smoothly in time, the
noise is white, and a cubic over half a second follows arcs and speed changes with
negligible bias while cutting the noise about five times. A short occlusion is bridged
by the same cubic, fitted to the measurements on both sides of it, which follows the
curve the hand was drawing (a chord or a spline through noisy end samples would not).
The filter is linear, so its effect on the noise is known (`smoothing_gain`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import correlate1d, median_filter
from scipy.signal import savgol_coeffs


@dataclass(frozen=True)
class Track:
    """Tip positions on a uniform time grid."""

    t_s: np.ndarray          # (M,) grid times
    p_mm: np.ndarray         # (M, 3) positions; NaN inside long gaps
    measured: np.ndarray     # (M,) bool: a real sample lies within half a step
    run: np.ndarray          # (M,) int: index of the contiguous run, -1 inside long gaps
    dt_s: float

    def runs(self) -> list[np.ndarray]:
        """Grid indices of each contiguous run, in time order."""
        return [np.flatnonzero(self.run == r) for r in np.unique(self.run[self.run >= 0])]

    def between(self, t_start_s: float, t_end_s: float) -> "Track":
        """The part of the track from t_start_s to t_end_s, both included."""
        inside = (self.t_s >= t_start_s) & (self.t_s <= t_end_s)
        return Track(self.t_s[inside], self.p_mm[inside], self.measured[inside], self.run[inside], self.dt_s)


def resample_uniform(t_s: np.ndarray, p_mm: np.ndarray, max_gap_s: float) -> Track:
    """Put the finite rows of (t_s, p_mm) on a grid of the median sampling step.

    Needs at least two finite rows and strictly increasing times (checked upstream).
    """
    valid = np.all(np.isfinite(p_mm), axis=1)
    t_valid, p_valid = t_s[valid], p_mm[valid]
    dt = float(np.median(np.diff(t_valid)))
    count = int(np.floor((t_valid[-1] - t_valid[0]) / dt + 1e-9)) + 1
    grid = t_valid[0] + dt * np.arange(count)
    # Each grid point's neighbouring samples: is the gap around it short enough to bridge?
    after = np.clip(np.searchsorted(t_valid, grid), 1, len(t_valid) - 1)
    gap = t_valid[after] - t_valid[after - 1]
    bridged = gap <= max_gap_s
    nearest_offset = np.minimum(np.abs(t_valid[after] - grid), np.abs(grid - t_valid[after - 1]))
    measured = nearest_offset <= 0.5 * dt + 1e-12
    positions = np.column_stack([np.interp(grid, t_valid, p_valid[:, k]) for k in range(3)])
    positions[~bridged] = np.nan
    run = np.cumsum(np.concatenate([[bridged[0]], bridged[1:] & ~bridged[:-1]])) - 1
    run = np.where(bridged, run, -1)
    return Track(grid, positions, measured & bridged, run, dt)


def odd_window(window_s: float, dt_s: float, minimum: int) -> int:
    """A filter length in samples: odd, at least `minimum`."""
    samples = max(int(round(window_s / dt_s)), minimum)
    return samples + 1 - samples % 2


def local_polynomial(values: np.ndarray, weights: np.ndarray, window: int, order: int,
                     deriv: int = 0) -> np.ndarray:
    """Savitzky-Golay that skips missing samples: at every grid point, the least-squares
    polynomial of `order` through the samples of weight 1 within `window`, evaluated
    there (deriv 0) or its slope per sample (deriv 1).

    With every weight 1 this is exactly the Savitzky-Golay filter; with occluded
    samples at weight 0 it fits through the gap instead of through guessed values. A
    fit needs measurements over at least half its window; deeper inside an occlusion
    the window is doubled (and the order raised by two, to follow the longer stretch
    of curve) until it has them, at most `MAX_WIDENING` times; NaN beyond that.
    """
    out = np.full(values.shape, np.nan)
    missing = np.ones(len(values), dtype=bool)
    for widening in range(MAX_WIDENING + 1):
        coefficients, _ = _window_fits(values, weights, window, order)
        fitted = coefficients[:, deriv] / ((window // 2) ** deriv)
        fill = missing & np.all(np.isfinite(fitted), axis=1)
        out[fill] = fitted[fill]
        missing &= ~fill
        if not missing.any():
            break
        window, order = 2 * window + 1, order + 2
    return out


MAX_WIDENING = 2
# A centred fit this many times worse (residual per degree of freedom) than a one-sided
# one straddles a corner; pure noise keeps the ratio near 1.
CORNER_RATIO = 3.0
# A weaker ratio still marks a corner where the centred residual also stands out from the
# run's (a slow corner under hand wander, which inflates both residuals alike).
WEAK_CORNER_RATIO = 1.5
RESIDUAL_PEAK = 6.0
# Both sides of a corner move: the slower at least this fraction of the faster's speed.
MOVING_SIDES = 0.3


def corner_preserving_polynomial(values: np.ndarray, weights: np.ndarray, window: int, order: int,
                                 side_order: int = 2) -> np.ndarray:
    """`local_polynomial` (deriv 0) that does not round corners off.

    A hand tracing a sharp corner without slowing down makes a kink in time that no
    centred polynomial can follow: it cuts the corner by a good part of a millimetre.
    Where the centred fit's residual per degree of freedom is more than CORNER_RATIO
    times that of a one-sided fit of `side_order` (the window ending at the point, or the
    one starting there), or more than WEAK_CORNER_RATIO times and RESIDUAL_PEAK times
    the run's typical residual with both sides moving, a corner spoils it: the point
    takes the one-sided fit on its own side of the corner (at measured samples only),
    and the sample nearest the corner moves onto the meeting point of the two sides.
    Elsewhere this is exactly `local_polynomial`.

    The residuals are compared in units of each axis's own white noise: summed in
    millimetres, the camera's depth axis (ten times noisier than the others) would
    drown a corner drawn across the two quiet ones.
    """
    smoothed = local_polynomial(values, weights, window, order)
    scale = _noise_units(values, weights.astype(bool))
    _, centred_noise = _window_fits(values / scale, weights, window, order)
    side, side_noise = _window_fits(values / scale, weights, window, side_order)
    side = side * scale
    half = window // 2
    # The window ending at i is the one centred at i - half, evaluated at its end u = +1;
    # the window starting at i is centred at i + half, evaluated at u = -1.
    # Slopes likewise: d/du of sum c_k u^k is sum k c_k u^(k-1).
    powers = np.arange(side_order + 1)
    at_end = side.sum(axis=1)
    at_start = (side * ((-1.0) ** powers)[None, :, None]).sum(axis=1)
    end_slope_here = (side * powers[None, :, None]).sum(axis=1)
    start_slope_here = (side * (powers * (-1.0) ** (powers - 1))[None, :, None]).sum(axis=1)

    def shifted(array: np.ndarray, by: int) -> np.ndarray:
        out = np.full_like(array, np.nan)
        if by > 0:
            out[by:] = array[:-by]
        else:
            out[:by] = array[-by:]
        return out

    ending, ending_noise = shifted(at_end, half), shifted(side_noise, half)
    starting, starting_noise = shifted(at_start, -half), shifted(side_noise, -half)
    end_slope, start_slope = shifted(end_slope_here, half), shifted(start_slope_here, -half)
    # The run's typical centred residual, in noise units (1 for white noise alone; more where
    # the hand wanders); never below the white noise itself.
    finite = centred_noise[np.isfinite(centred_noise)]
    typical = max(float(np.median(finite)) if finite.size else 1.0, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = centred_noise / np.fmin(ending_noise, starting_noise)
        end_speed, start_speed = np.linalg.norm(end_slope, axis=1), np.linalg.norm(start_slope, axis=1)
        moving = np.fmin(end_speed, start_speed) >= MOVING_SIDES * np.fmax(end_speed, start_speed)
        # (The weak rule leaves starts and stops alone: there the one-sided fit only adds noise.)
        corner = (ratio > CORNER_RATIO) | ((ratio > WEAK_CORNER_RATIO) & (centred_noise > RESIDUAL_PEAK * typical)
                                           & moving)
    # Within each stretch a corner spoils, the corner is the split where the window ending
    # there and the one starting after it fit best together (a change point: much sharper
    # than the peak of the centred residual, which is flat over a few samples, and each
    # sample misplaced puts the corner inside a window evaluated at its end). Before it
    # the window ending at the point is clean, after it the one starting there. (Choosing
    # by the smaller residual per point instead lets a window with the corner at its far
    # end win by chance, and an end evaluation is most sensitive to its end samples.)
    best = np.full_like(smoothed, np.nan)
    apexes = []
    for first, last in _runs(corner):
        apex = _corner_index(first, last, centred_noise, ending_noise, starting_noise)
        apexes.append(apex)
        for one_sided, one_sided_noise, span in ((ending, ending_noise, slice(first, apex + 1)),
                                                 (starting, starting_noise, slice(apex + 1, last + 1))):
            with np.errstate(invalid="ignore"):
                clean = centred_noise[span] > WEAK_CORNER_RATIO * one_sided_noise[span]
            best[span][clean] = one_sided[span][clean]
    # Only at measured samples: inside an occlusion a one-sided fit would extrapolate.
    use = np.all(np.isfinite(best), axis=1) & weights.astype(bool)
    smoothed[use] = best[use]
    _place_corners(smoothed, apexes, use, end_slope, start_slope)
    return smoothed


def _place_corners(smoothed: np.ndarray, apexes: list[int], use: np.ndarray, end_slope: np.ndarray,
                   start_slope: np.ndarray) -> None:
    """In place: each corner falls between two samples, and the chord between them cuts it
    (by up to half a sample's travel), so the sample nearer to it moves onto the meeting
    point of the two sides' tangents."""
    for apex in apexes:
        if apex + 1 >= len(smoothed) or not (use[apex] and use[apex + 1]):
            continue
        point = _tangents_meet(smoothed[apex], end_slope[apex], smoothed[apex + 1], start_slope[apex + 1])
        if point is not None:
            before, after = np.linalg.norm(point - smoothed[apex]), np.linalg.norm(point - smoothed[apex + 1])
            smoothed[apex if before <= after else apex + 1] = point


def _tangents_meet(p: np.ndarray, dp: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray | None:
    """Midpoint of the closest approach of the lines p + a dp and q + b dq, when it lies
    between them (within two sample spacings of both); None for near-parallel tangents,
    and where one side hardly moves."""
    gap, speed_p, speed_q = float(np.linalg.norm(q - p)), float(np.linalg.norm(dp)), float(np.linalg.norm(dq))
    if gap == 0 or min(speed_p, speed_q) < MOVING_SIDES * max(speed_p, speed_q):
        return None  # a start or a stop: the resting side has no direction to meet
    u, v = dp / speed_p, dq / speed_q
    if abs(float(u @ v)) > np.cos(np.radians(20)):
        return None
    (a, b), *_ = np.linalg.lstsq(np.column_stack([u, -v]), q - p, rcond=None)
    if not (0 <= a <= 2 * gap and -2 * gap <= b <= 0):
        return None
    return 0.5 * (p + a * u + q + b * v)


def _corner_index(first: int, last: int, centred_noise: np.ndarray, ending_noise: np.ndarray,
                  starting_noise: np.ndarray) -> int:
    """The last sample before the corner within [first, last] (see the caller)."""
    split = ending_noise[first:last] + starting_noise[first + 1:last + 1]
    if np.all(np.isnan(split)):   # a one-sample stretch, or no side fits: the centred residual's peak
        return first + int(np.nanargmax(centred_noise[first:last + 1]))
    return first + int(np.nanargmin(split))


def _noise_units(values: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """(3,) each axis's white-noise sigma (`white_noise_sigma`), floored so no axis divides by ~0."""
    sigma = white_noise_sigma(values, measured)
    if sigma is None or not np.any(sigma > 0):
        return np.ones(values.shape[1])
    return np.maximum(sigma, 1e-3 * sigma.max())


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] index pairs of the runs of True in `flags`."""
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.diff(padded)
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def _window_fits(values: np.ndarray, weights: np.ndarray, window: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Centred fits at every grid point: coefficients (M, order + 1, 3) in the offset
    scaled to [-1, 1] over the window, and the residual variance per degree of freedom
    (M,); NaN where fewer than half the window's samples are measured.

    The fits use running sums of powers of the offset (one correlation per moment), so
    the cost is linear in the number of samples.
    """
    half = window // 2
    u = np.arange(-half, half + 1) / half      # offsets scaled to [-1, 1] for conditioning
    w = weights.astype(float)
    y = np.where(weights[:, None], values, 0.0)
    # correlate1d sums kernel[j] * x[i + j - half]: the moments of the samples around i.
    moments = np.stack([correlate1d(w, u ** m, mode="constant") for m in range(2 * order + 1)], axis=1)
    normal = moments[:, np.add.outer(np.arange(order + 1), np.arange(order + 1))]   # (M, k, k)
    rhs = np.stack([correlate1d(y, u ** m, axis=0, mode="constant") for m in range(order + 1)], axis=1)
    count = moments[:, 0]
    enough = count >= max(order + 2, half + 1)
    coefficients = np.full((len(values), order + 1, values.shape[1]), np.nan)
    noise = np.full(len(values), np.nan)
    if np.any(enough):
        coefficients[enough] = np.linalg.solve(normal[enough], rhs[enough])
        squares = correlate1d(np.sum(y * y, axis=1), np.ones(window), mode="constant")
        residual = squares[enough] - np.einsum("nkd,nkd->n", coefficients[enough], rhs[enough])
        noise[enough] = np.maximum(residual, 0.0) / (count[enough] - order - 1)
    return coefficients, noise


def _filter_runs(track: Track, apply) -> np.ndarray:
    """Apply a filter to each run; where an occlusion left a fit too few samples, interpolate."""
    out = np.full_like(track.p_mm, np.nan)
    for indices in track.runs():
        filtered = apply(track.p_mm[indices], track.measured[indices])
        known = np.all(np.isfinite(filtered), axis=1)
        if known.any() and not known.all():
            for axis in range(filtered.shape[1]):
                filtered[~known, axis] = np.interp(np.flatnonzero(~known), np.flatnonzero(known),
                                                   filtered[known, axis])
        out[indices] = filtered
    return out


def smoothed_positions(track: Track, window_s: float, polyorder: int = 3, median_window: int = 5,
                       preserve_corners: bool = True) -> np.ndarray:
    """(M, 3) median- then Savitzky-Golay-smoothed positions; NaN inside long gaps.

    Only measured samples enter the fits; grid points in short occlusions get the value
    of the local fit through the measurements around them. With `preserve_corners`,
    sharp corners keep their shape (`corner_preserving_polynomial`).
    """
    window = odd_window(window_s, track.dt_s, polyorder + 2)
    fit = corner_preserving_polynomial if preserve_corners else local_polynomial

    def smooth(points: np.ndarray, measured: np.ndarray) -> np.ndarray:
        despiked = median_filter(points, size=(median_window, 1), mode="nearest")
        return fit(despiked, measured, window, polyorder)

    return _filter_runs(track, smooth)


def smoothing_gain(window_s: float, dt_s: float, polyorder: int = 3) -> float:
    """Standard deviation of the smoothed output per unit of white input noise."""
    window = odd_window(window_s, dt_s, polyorder + 2)
    return float(np.sqrt(np.sum(savgol_coeffs(window, polyorder) ** 2)))


def white_noise_sigma(points: np.ndarray, measured: np.ndarray) -> np.ndarray | None:
    """(3,) per-axis white-noise estimate of one run of samples; None with fewer than 10 usable.

    Second differences of white noise have variance 6 sigma^2, and at mocap rates the
    hand's own acceleration contributes little to them; a median absolute deviation
    keeps the estimate robust to the fast parts of the motion.
    """
    d2 = np.diff(points, n=2, axis=0)
    d2 = d2[measured[1:-1] & measured[:-2] & measured[2:]]
    if len(d2) < 10:
        return None
    return 1.4826 * np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) / np.sqrt(6)


def noise_sigma_mm(track: Track) -> np.ndarray:
    """(3,) per-axis white-noise estimate from the measured samples of every run (`white_noise_sigma`)."""
    sigmas = []
    for indices in track.runs():
        ok = track.measured[indices]
        sigma = white_noise_sigma(track.p_mm[indices], ok)
        if sigma is not None:
            sigmas.append((int(np.sum(ok[1:-1] & ok[:-2] & ok[2:])), sigma))
    if not sigmas:
        return np.zeros(3)
    weights = np.array([n for n, _ in sigmas], dtype=float)
    return np.average(np.array([s for _, s in sigmas]), axis=0, weights=weights)


def thin_polyline(points: np.ndarray, min_spacing_mm: float) -> np.ndarray:
    """Keep a vertex only once it is `min_spacing_mm` from the last kept one (rests collapse).

    The last vertex is always kept, so the path still ends where it ended.
    """
    if len(points) == 0:
        return points
    kept = [0]
    anchor = points[0]
    for index in range(1, len(points)):
        if np.linalg.norm(points[index] - anchor) >= min_spacing_mm:
            kept.append(index)
            anchor = points[index]
    if kept[-1] != len(points) - 1:
        if len(kept) > 1 and np.linalg.norm(points[-1] - points[kept[-1]]) < min_spacing_mm:
            kept[-1] = len(points) - 1
        else:
            kept.append(len(points) - 1)
    return points[kept]


def collapse_ends(points: np.ndarray, radius_mm: float) -> np.ndarray:
    """Replace the cluster at each end of a path (a rest, jittering in place) by its mean.

    The leading points that stay within `radius_mm` of the first become one point,
    their mean, and likewise at the end: a path then starts and ends at the best
    estimate of where the tip rested, without a knot of tiny back-and-forth steps.
    """
    def leading_count(path: np.ndarray) -> int:
        far = np.flatnonzero(np.linalg.norm(path - path[0], axis=1) > radius_mm)
        return int(far[0]) if len(far) else len(path)

    head = leading_count(points)
    tail = leading_count(points[::-1])
    if head + tail >= len(points):  # the whole path is one cluster
        return points.mean(axis=0, keepdims=True)
    return np.concatenate([points[:head].mean(axis=0, keepdims=True), points[head:len(points) - tail],
                           points[len(points) - tail:].mean(axis=0, keepdims=True)])


def attach_ends(points: np.ndarray, start: np.ndarray, end: np.ndarray, radius_mm: float) -> np.ndarray:
    """The path from `start` to `end` through `points`, without the knots around them.

    Leading points within `radius_mm` of `start` and trailing points within it of `end`
    (the tip jittering at its rest point) are dropped; `start` and `end` (the rest
    positions) take their place.
    """
    far_from_start = np.flatnonzero(np.linalg.norm(points - start, axis=1) > radius_mm)
    far_from_end = np.flatnonzero(np.linalg.norm(points - end, axis=1) > radius_mm)
    if len(far_from_start) == 0 or len(far_from_end) == 0 or far_from_start[0] > far_from_end[-1]:
        return np.stack([start, end])
    return np.concatenate([start[None], points[far_from_start[0]:far_from_end[-1] + 1], end[None]])

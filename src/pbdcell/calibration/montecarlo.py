"""Monte Carlo engine of the published synthetic calibration test (algorithms.md section 7).

Pure: a configuration and a seeded numpy Generator in, arrays of errors out. Every trial
draws a random true pose and fresh edge positions; all methods are fitted on the *same*
traces, so their comparison is paired, and the Cramer-Rao bound is sampled for that trial's
own design.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from .corner_model import FREE, PERPENDICULAR, cramer_rao_bound
from .fit import fit_user_frame
from .uncertainty import ball_corner_user, point_jacobian

NOISE_READINGS = ("rms3d", "per_axis")  # "sigma = 1 mm" as the 3-D RMS, or per axis
BOUND = "bound"  # the Cramer-Rao bound of the perpendicular (square-corner) model
BOUND_FREE = "bound_free"  # that of the larger model with a free edge angle
BOUND_NAMES = {PERPENDICULAR: BOUND, FREE: BOUND_FREE}
METRICS = ("origin_mm", "x_axis_deg", "z_axis_deg", "rotation_deg")


@dataclass(frozen=True)
class SyntheticTest:
    """The published test by default: two 400 mm edges, 100 points each, dense at both ends, sigma 1 mm."""

    edge_length_mm: float = 400.0
    points_per_edge: int = 100
    noise_mm: float = 1.0
    noise_reading: str = "rms3d"
    corner_gap_mm: float = 0.0  # the traces start this far from the corner
    edge_angle_deg: float = 90.0
    tip_radius_mm: float = 0.0
    cuboid_height_mm: float = 0.0
    y_edge_length_mm: float | None = None  # None: same as X
    y_points: int | None = None  # None: same as X
    y_noise_mm: float | None = None  # None: same as X
    rest_points: int = 0  # resting points added at both ends of each stroke

    @property
    def noise_per_axis_mm(self) -> float:
        return self.noise_mm / np.sqrt(3.0) if self.noise_reading == "rms3d" else self.noise_mm

    @property
    def y_noise_per_axis_mm(self) -> float:
        if self.y_noise_mm is None:
            return self.noise_per_axis_mm
        return replace(self, noise_mm=self.y_noise_mm).noise_per_axis_mm

    def with_(self, **changes) -> SyntheticTest:
        return replace(self, **changes)


def _arc_length_table(samples: int = 20001) -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(0.0, 1.0, samples)
    y = 1.0 - (2.0 * x - 1.0) ** 4
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return arc / arc[-1], x


_ARC_FRACTION, _ARC_X = _arc_length_table()


def end_dense_fractions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted fractions along an edge, uniform by arc length along y = 1 - (2x - 1)^4 (reading A)."""
    return np.sort(np.interp(rng.random(n), _ARC_FRACTION, _ARC_X))


def edge_positions(config: SyntheticTest, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Along-edge positions (mm from the corner) of the X-line and Y-line points."""
    length_y = config.edge_length_mm if config.y_edge_length_mm is None else config.y_edge_length_mm
    n_y = config.points_per_edge if config.y_points is None else config.y_points
    gap = config.corner_gap_mm

    def positions(length, n):
        return gap + (length - gap) * end_dense_fractions(n, rng)

    return positions(config.edge_length_mm, config.points_per_edge), positions(length_y, n_y)


def ball_lines_user(config: SyntheticTest, t_x: np.ndarray, t_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free ball centres (user coordinates) rolling outside the cuboid along its two bottom edges."""
    r, h = config.tip_radius_mm, config.cuboid_height_mm
    alpha = np.radians(config.edge_angle_deg)
    along_y = np.array([np.cos(alpha), np.sin(alpha), 0.0])
    outward_y = np.array([-np.sin(alpha), np.cos(alpha), 0.0])
    lift = np.array([0.0, 0.0, -h + r])
    x_line = lift + np.array([0.0, -r, 0.0]) + np.outer(t_x, [1.0, 0.0, 0.0])
    y_line = lift + r * outward_y + np.outer(t_y, along_y)
    return x_line, y_line


@dataclass(frozen=True)
class Trial:
    x_line: np.ndarray  # time-ordered tip positions, mocap mm
    y_line: np.ndarray
    origin_mocap_mm: np.ndarray  # truth
    R_mocap_from_user: np.ndarray
    t_x_mm: np.ndarray  # the along-edge positions of the moving points
    t_y_mm: np.ndarray


def synthetic_trial(config: SyntheticTest, rng: np.random.Generator) -> Trial:
    """One random pose, one pair of noisy traces; each stroke runs either way.

    The moving part is drawn first and the resting clouds last, so the same generator state
    gives the same moving points with or without rests (paired comparisons).
    """
    rotation = Rotation.random(random_state=rng).as_matrix()
    origin = rng.uniform(-1000.0, 1000.0, 3)
    t_x, t_y = edge_positions(config, rng)
    clean_x, clean_y = ball_lines_user(config, t_x, t_y)
    sigmas = (config.noise_per_axis_mm, config.y_noise_per_axis_mm)
    moving = []
    for clean, sigma in zip((clean_x, clean_y), sigmas):
        if rng.random() < 0.5:
            clean = clean[::-1]
        moving.append(clean + rng.normal(0.0, sigma, clean.shape))
    traces = []
    for noisy, sigma in zip(moving, sigmas):
        if config.rest_points:
            noise = rng.normal(0.0, sigma, (2, config.rest_points, 3))
            noisy = np.vstack([noisy[0] + noise[0], noisy, noisy[-1] + noise[1]])
        traces.append(origin + noisy @ rotation.T)
    return Trial(traces[0], traces[1], origin, rotation, t_x, t_y)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)))


def frame_errors(origin, rotation, true_origin, true_rotation) -> dict[str, float]:
    """Origin displacement (mm) and angles (deg) of the X axis, Z axis and whole rotation."""
    relative = Rotation.from_matrix(true_rotation.T @ rotation)
    return {
        "origin_mm": float(np.linalg.norm(origin - true_origin)),
        "x_axis_deg": _angle_deg(rotation[:, 0], true_rotation[:, 0]),
        "z_axis_deg": _angle_deg(rotation[:, 2], true_rotation[:, 2]),
        "rotation_deg": float(np.degrees(relative.magnitude())),
    }


def bound_sample(config: SyntheticTest, t_x, t_y, rng: np.random.Generator, model: str = PERPENDICULAR) -> dict:
    """Errors of one draw from N(0, CRLB) for this design: what an efficient estimator would give."""
    covariance = cramer_rao_bound(t_x, t_y, sigma_mm=config.noise_per_axis_mm, sigma_y_mm=config.y_noise_per_axis_mm,
                                  edge_angle_deg=config.edge_angle_deg, model=model)
    params = rng.multivariate_normal(np.zeros(len(covariance)), covariance)
    ball_corner, d_ball_corner = ball_corner_user(np.radians(config.edge_angle_deg), config.tip_radius_mm,
                                                  config.cuboid_height_mm)
    origin_error = point_jacobian(np.zeros(3), ball_corner, d_ball_corner, model) @ params
    theta = params[3:6]
    return {
        "origin_mm": float(np.linalg.norm(origin_error)),
        "x_axis_deg": float(np.degrees(np.hypot(theta[1], theta[2]))),
        "z_axis_deg": float(np.degrees(np.hypot(theta[0], theta[1]))),
        "rotation_deg": float(np.degrees(np.linalg.norm(theta))),
    }


def simulate(
    config: SyntheticTest,
    n_trials: int,
    rng: np.random.Generator,
    *,
    methods: tuple[str, ...] = ("paper", "optimal"),
    bound_models: tuple[str, ...] = (PERPENDICULAR, FREE),
    fit_options: dict | None = None,
    on_trial: Callable[[int], None] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """Errors per trial: {method, "bound" or "bound_free": {metric: array of n_trials}}."""
    trial_rngs, bound_rng = rng.spawn(n_trials), rng.spawn(1)[0]
    names = list(methods) + [BOUND_NAMES[model] for model in bound_models]
    errors = {name: {metric: np.empty(n_trials) for metric in METRICS} for name in names}
    options = dict(tip_radius=config.tip_radius_mm, cuboid_height=config.cuboid_height_mm) | (fit_options or {})
    for i in range(n_trials):
        trial = synthetic_trial(config, trial_rngs[i])
        results = {}
        for method in methods:
            fit = fit_user_frame(trial.x_line, trial.y_line, method=method, **options)
            results[method] = frame_errors(fit.origin_mocap_mm, fit.R_mocap_from_user, trial.origin_mocap_mm,
                                           trial.R_mocap_from_user)
        for model in bound_models:
            results[BOUND_NAMES[model]] = bound_sample(config, trial.t_x_mm, trial.t_y_mm, bound_rng, model)
        for name, values in results.items():
            for metric, value in values.items():
                errors[name][metric][i] = value
        if on_trial:
            on_trial(i + 1)
    return errors


def summarize(errors: dict[str, dict[str, np.ndarray]]) -> dict[str, dict[str, dict[str, float]]]:
    """Median and 95.45th percentile of every metric of every method."""
    return {
        name: {
            metric: {"median": float(np.median(values)), "p9545": float(np.percentile(values, 95.45))}
            for metric, values in metrics.items()
        }
        for name, metrics in errors.items()
    }


# the sensitivity rows: one parameter varied from the published test at a time
SENSITIVITY = {
    "points_per_edge": (50, 100, 200, 1000),
    "edge_length_mm": (200.0, 400.0, 800.0),
    "noise_mm": (0.5, 1.0, 2.0),
    "corner_gap_mm": (0.0, 20.0, 50.0),
}


def sensitivity_configs(base: SyntheticTest) -> list[tuple[str, float, SyntheticTest]]:
    return [(name, value, base.with_(**{name: value})) for name, values in SENSITIVITY.items() for value in values]

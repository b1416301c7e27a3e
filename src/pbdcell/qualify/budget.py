"""The error budget (as the published Table 1) and the side-by-side table, from report stages.

Every row says where its number comes from: `measured` by this cell (with its sample
count), or `unknown` when nothing the cell records can measure it. Published values
are from method.md.
"""
from __future__ import annotations

from . import figures as fig

# Antonelli & Astanin 2016: repeatability of each stage, mm (None = unknown there too)
PUBLISHED_BUDGET = {
    "pointer_cmm": 0.01,
    "mocap": None,
    "tip": 0.2,
    "frame_fit": 0.1,
    "angular_1m": 2.3,
    "demonstration": None,
    "approximation": "arbitrary (planner tolerance)",
    "robot_frame": None,
    "robot": 0.05,
}

PUBLISHED_SIDE_BY_SIDE = {
    "tip_sigma": "0.014 / 0.015 / 0.15",
    "synthetic_origin": "0.10 / 0.18",
    "synthetic_x_axis": "0.020 / 0.034",
    "frame_origin_sigma": "0.8 / 0.3 / 0.9",
    "frame_x_angle": "0.13 (s 0.08)",
    "transverse_1m": "2.3",
    "form_error": "0.4 / 0.6 / 2.6",
}


def _value(section: dict | None, *path: str):
    """A figure's value down `path`, or None where the report has no such figure."""
    node = section
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node.get("value") if isinstance(node, dict) else None


def _samples(section: dict | None, *path: str) -> int | None:
    node = section
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node.get("samples") if isinstance(node, dict) else None


def _row(stage: str, key: str, value, samples, how: str) -> dict:
    return {"stage": stage, "published_mm": PUBLISHED_BUDGET[key], "measured_mm": value,
            "samples": samples, "status": "unknown" if value is None else "measured", "how": how}


def error_budget(stages: dict, *, simulated: bool) -> list[dict]:
    """Rows of the budget, camera to weld; the last row combines the known ones (RSS)."""
    tip, cal = stages.get("tip"), (stages.get("calibration") or {}).get("optimal")
    demo = stages.get("demonstration") or {}
    execution = (stages.get("execution") or {}).get("arcs")
    tip_axes = [a for a in ("x", "y", "depth", "z") if _value(tip, "figures", f"sigma_{a}") is not None]
    tip_worst = max((_value(tip, "figures", f"sigma_{a}") for a in tip_axes), default=None)
    origin = [_value(cal, "figures", f"origin_sigma_{a}") for a in "xyz"]
    origin_rss = fig.rss(origin) if cal else None
    robot = {k: v for k, v in (((stages.get("real_cell") or {}).get("profile") or {}).get("sources") or {}).items()
             if k.startswith("robot.")}
    nothing = "simulated: exact by construction, so not measured" if simulated else "not recorded by the cell"
    modelled = ("simulated: the robot model acts on the executed path ({}), not measured on its own; its share of "
                "the form error is in the real cell's budget by ablation")
    rows = [
        _row("CMM of the pointer", "pointer_cmm", None, None,
             "the pointer model is taken as measured; the cell has no reference to check it against"),
        _row("mocap at 1 m (markers alone)", "mocap", None, None,
             "not separable from the tip figure without a second instrument"),
        _row("tip (mocap + pointer model fitting), worst-axis s_r", "tip", tip_worst,
             _samples(tip, "figures", f"sigma_{tip_axes[-1]}") if tip_axes else None,
             "pointer on a fixed support, tracked frame by frame"),
        _row("line and frame fitting: origin s_r (RSS of axes)", "frame_fit", origin_rss,
             _samples(cal, "figures", "origin_sigma_x"), "repeated calibrations of the cell"),
        _row("angular error carried 1 m along X", "angular_1m",
             _value(cal, "figures", "transverse_at_lever_rms"), _samples(cal, "figures", "transverse_at_lever_rms"),
             "RMS scatter across X of the point 1 m along X, over the repeated calibrations"),
        _row("demonstration: s_r across the seam", "demonstration",
             _value(demo.get("precision"), "figures", "sigma_r"), _samples(demo.get("precision"), "figures", "sigma_r"),
             "repeated demonstrations of one seam, smoothed, normal-plane scatter"),
        _row("program path approximation: max two-sided deviation", "approximation",
             _value((demo.get("approximation") or {}).get("arcs"), "figures", "max"),
             _samples((demo.get("approximation") or {}).get("arcs"), "figures", "max"),
             "program vs smoothed demonstration, every seam planned"),
        _row("robot user frame definition", "robot_frame", None, None,
             modelled.format(f"three touches, {robot['robot.user_frame']['touch_sigma_mm']:g} mm each")
             if "robot.user_frame" in robot else nothing),
        _row("robot repeatability", "robot", None, None,
             modelled.format(f"ISO 9283 RP {robot['robot.repeatability']['rp_mm']:g} mm")
             if "robot.repeatability" in robot else nothing + " (datasheet ISO 9283 RP 0.05 mm)"),
    ]
    # near the origin: the 1 m extrapolation is a different place on the work, not a further error
    near_origin = [rows[i]["measured_mm"] for i in (2, 3, 5, 6)]
    known = [v for v in near_origin if v is not None]
    rows.append({"stage": "end to end near the origin: RSS of the measured rows above (tip, frame, demonstration, "
                          "approximation)",
                 "published_mm": None, "measured_mm": fig.rss(known) if known else None, "samples": None,
                 "status": "computed",
                 "how": "root sum of squares, unknown rows left out; an upper bound: the planner smooths the "
                        "per-frame tip noise, and the approximation row is a maximum, not a sigma"})
    rows.append({"stage": "end to end: form error of executed programs, median / max", "published_mm": "0.4 / 2.6",
                 "measured_mm": _value(execution, "figures", "median"),
                 "measured_max_mm": _value(execution, "figures", "max"),
                 "samples": _samples(execution, "figures", "median"),
                 "status": "measured" if execution else "unknown", "how": "pen trace against the known seam"})
    return rows


def _triple(values, digits: int) -> str | None:
    if any(v is None for v in values):
        return None
    return " / ".join(f"{v:.{digits}f}" for v in values)


def side_by_side(stages: dict) -> list[dict]:
    """The published experiments next to this cell's (simulated) results."""
    tip = stages.get("tip")
    cal = stages.get("calibration") or {}
    synthetic = (stages.get("synthetic_calibration") or {}).get("readings", {}).get("rms3d", {}).get("summary", {})
    execution = stages.get("execution") or {}
    rows = [{"experiment": "tip repeatability s_r x / y / depth (mm)", "published": PUBLISHED_SIDE_BY_SIDE["tip_sigma"],
             "pbdcell": _triple([_value(tip, "figures", f"sigma_{a}") for a in ("x", "y", "depth")], 4),
             "samples": _samples(tip, "figures", "sigma_x")},
            {"experiment": "tip trueness: length of the bias of the mean from the true tip (mm)", "published": None,
             "pbdcell": None if _value(tip, "trueness", "bias_length") is None else
             f"{_value(tip, 'trueness', 'bias_length'):.4f}", "samples": _samples(tip, "trueness", "bias_length")}]
    for name, label in (("paper", "published method"), ("optimal", "pbdcell (optimal)"), ("bound", "Cramer-Rao bound")):
        s = synthetic.get(name)
        rows.append({"experiment": f"synthetic frame fit, origin median / P95.45 (mm): {label}",
                     "published": PUBLISHED_SIDE_BY_SIDE["synthetic_origin"],
                     "pbdcell": None if s is None else f"{s['origin_mm']['median']:.3f} / {s['origin_mm']['p9545']:.3f}",
                     "samples": (stages.get("synthetic_calibration") or {}).get("trials")})
        rows.append({"experiment": f"synthetic frame fit, X axis median / P95.45 (deg): {label}",
                     "published": PUBLISHED_SIDE_BY_SIDE["synthetic_x_axis"],
                     "pbdcell": None if s is None else f"{s['x_axis_deg']['median']:.4f} / {s['x_axis_deg']['p9545']:.4f}",
                     "samples": (stages.get("synthetic_calibration") or {}).get("trials")})
    for method, label in (("paper", "published method"), ("optimal", "pbdcell (optimal)")):
        c = cal.get(method)
        rows += [
            {"experiment": f"frame repeatability, origin s_r x / y / z mocap (mm): {label}",
             "published": PUBLISHED_SIDE_BY_SIDE["frame_origin_sigma"],
             "pbdcell": _triple([_value(c, "figures", f"origin_sigma_{a}") for a in "xyz"], 4),
             "samples": _samples(c, "figures", "origin_sigma_x")},
            {"experiment": f"frame repeatability, X angle vs mean, mean (s) (deg): {label}",
             "published": PUBLISHED_SIDE_BY_SIDE["frame_x_angle"],
             "pbdcell": None if c is None else
             f"{_value(c, 'figures', 'x_angle_mean'):.4f} ({_value(c, 'figures', 'x_angle_sigma'):.4f})",
             "samples": _samples(c, "figures", "x_angle_mean")},
            {"experiment": f"transverse error 1 m along X at the mean angle (mm): {label}",
             "published": PUBLISHED_SIDE_BY_SIDE["transverse_1m"],
             "pbdcell": None if c is None else f"{_value(c, 'figures', 'transverse_at_lever_from_mean_angle'):.3f}",
             "samples": _samples(c, "figures", "x_angle_mean")},
        ]
    bound = (cal.get("optimal") or {}).get("bound")
    rows.append({"experiment": "frame repeatability, origin s_r x / y / z mocap (mm): Cramer-Rao bound at each fit",
                 "published": None, "pbdcell": _triple([_value(bound, f"origin_sigma_{a}") for a in "xyz"], 4),
                 "samples": _samples(bound, "origin_sigma_x")})
    for name, label in (("arcs", "pbdcell, lines + arcs"), ("chords", "lines only (chords)")):
        e = execution.get(name)
        rows.append({"experiment": f"form error, S seam, median / IQR / max (mm): {label}",
                     "published": PUBLISHED_SIDE_BY_SIDE["form_error"],
                     "pbdcell": _triple([_value(e, "figures", k) for k in ("median", "iqr", "max")], 3),
                     "samples": _samples(e, "figures", "median")})
    approximation = (stages.get("demonstration") or {}).get("approximation") or {}
    for name, label in (("arcs", "lines + arcs"), ("chords", "lines only (chords)")):
        a = approximation.get(name)
        rows.append({"experiment": f"robot motions per S seam, median (max): {label}", "published": None,
                     "pbdcell": None if a is None else
                     f"{_value(a, 'figures', 'moves_median'):g} ({_value(a, 'figures', 'moves_max'):g})",
                     "samples": _samples(a, "figures", "moves_median")})
    return rows


def _plain(value, digits: int = 4) -> str:
    if value is None:
        return "unknown"
    if isinstance(value, str):
        return value
    return f"{value:.{digits}f}"


def format_budget(rows: list[dict]) -> str:
    """The budget as a Markdown table."""
    lines = ["| stage | published (mm) | this cell (mm) | samples | status |", "|---|---|---|---|---|"]
    for row in rows:
        measured = _plain(row["measured_mm"])
        if row.get("measured_max_mm") is not None:
            measured += " / " + _plain(row["measured_max_mm"])
        lines.append(f"| {row['stage']} | {_plain(row['published_mm'], 2) if row['published_mm'] is not None else 'unknown'}"
                     f" | {measured} | {row['samples'] if row['samples'] is not None else ''} | {row['status']} |")
    return "\n".join(lines)


def format_side_by_side(rows: list[dict]) -> str:
    """The side-by-side table as Markdown."""
    lines = ["| experiment | published | pbdcell | samples |", "|---|---|---|---|"]
    lines += [f"| {r['experiment']} | {r['published'] or '-'} | {r['pbdcell'] or 'unknown'} | "
              f"{r['samples'] if r['samples'] is not None else ''} |" for r in rows]
    return "\n".join(lines)

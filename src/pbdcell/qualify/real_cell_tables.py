"""The real-cell section of a qualification report as Markdown tables (light: no simulation
imports, the UI formats stored reports with it)."""
from __future__ import annotations

import statistics


def format_validation(rows: list[dict]) -> str:
    lines = ["| figure | published | simulated paper cell | ratio | within 30 % |", "|---|---|---|---|---|"]
    for r in rows:
        value = "unknown" if r["simulated"] is None else f"{r['simulated']:.3f}"
        ratio = "" if r["ratio"] is None else f"{r['ratio']:.2f}"
        ok = "" if r["within_30_percent"] is None else ("yes" if r["within_30_percent"] else "no")
        lines.append(f"| {r['what']} ({r['unit']}) | {r['published']:g} | {value} | {ratio} | {ok} |")
    return "\n".join(lines)


def format_shares(ablated: dict, table: dict) -> str:
    groups = list(ablated["only"])
    lines = ["| figure | all | " + " | ".join(f"{g} alone / removed" for g in groups) + " |",
             "|---|---|" + "---|" * len(groups)]
    for name, by_group in table.items():
        cells = []
        for g in groups:
            a, r = by_group[g]["alone"], by_group[g]["removed"]
            cells.append(f"{_pct(a)} / {_pct(r)}")
        lines.append(f"| {name} | {ablated['all'][name]:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.0f} %"


def format_beat(rows: list[dict]) -> str:
    lines = ["| figure | published (real) | published method (simulated) | pbdcell (simulated) | factor | >= 3x |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        def cell(v):
            return "not measured" if v is None else f"{v:.3f}"
        ok = "" if r["beaten_3x"] is None else ("yes" if r["beaten_3x"] else "no")
        factor = "" if r["factor"] is None else f"{r['factor']:.1f}"
        lines.append(f"| {r['what']} ({r['unit']}) | {r['published']:g} | {cell(r['published_method_simulated'])} | "
                     f"{cell(r['pbdcell'])} | {factor} | {ok} |")
    return "\n".join(lines)


def format_real_cell(section: dict) -> str:
    parts = [f"Cell profile: {section['profile']['name']}",
             "\nThe published real figures, reproduced (published method, published procedure):\n"
             + format_validation(section["validation"]),
             _format_campaigns(section.get("form_campaigns"), section.get("form_campaigns_within"),
                               section.get("form_calibrated_check"), section.get("form_campaigns_interval_95")),
             "\nForm error, the runs of several calibrations pooled:\n"
             + format_validation(section.get("validation_pooled_form") or []),
             "\nForm error, registered reading:\n" + format_validation(section["validation_registered_form"]),
             "\npbdcell's methods (calibration), each added to the previous:\n" + _format_methods(section["methods"]),
             "\npbdcell's methods (executed S seams, form error in the true frame), each added to the previous:\n"
             + _format_demo_methods(section.get("demonstration_methods") or {}),
             "\nBeating the real figures:\n" + format_beat(section["beat"])]
    if section.get("ablation"):
        a = section["ablation"]["campaign"]
        parts.append(f"\nError budget by ablation ({a['ablation_calibrations']} calibrations, "
                     f"{a['ablation_demonstrations']} demonstrations per ablated cell; variance share of each "
                     "figure explained by the group alone / lost when the group is removed):\n"
                     + format_shares(section["ablation"], section["shares"]))
    return "\n".join(parts)


def _format_methods(methods: dict) -> str:
    keys = ("origin_sigma_x", "origin_sigma_y", "origin_sigma_z", "x_angle_mean", "x_angle_sigma", "transverse_1m")
    lines = ["| method | origin s_r x / y / z (mm) | X angle mean (s) (deg) | transverse at 1 m (mm) |",
             "|---|---|---|---|"]
    for name, f in methods.items():
        lines.append(f"| {name} | {f[keys[0]]:.3f} / {f[keys[1]]:.3f} / {f[keys[2]]:.3f} | "
                     f"{f[keys[3]]:.3f} ({f[keys[4]]:.3f}) | {f[keys[5]]:.2f} |")
    return "\n".join(lines)


def _format_demo_methods(methods: dict) -> str:
    lines = ["| method | median / IQR / max (mm) | runs |", "|---|---|---|"]
    for name, f in methods.items():
        lines.append(f"| {name} | {f['median']:.3f} / {f['iqr']:.3f} / {f['max']:.3f} | {f['runs']} |")
    return "\n".join(lines)


def _percentiles(values: list[float]) -> list[float]:
    """P10, P25, median, P75, P90 (linear interpolation, as numpy's default)."""
    if len(values) < 2:
        return [float(values[0])] * 5
    cuts = statistics.quantiles(values, n=20, method="inclusive")  # 5 %, 10 %, ... 95 %
    return [cuts[1], cuts[4], cuts[9], cuts[14], cuts[17]]


def _format_campaigns(campaigns, within=None, check=None, interval=None) -> str:
    """The spread of the campaigns' form figures (one calibration each) and how many lie within 30 %."""
    if not campaigns:
        return ""
    lines = [f"\nForm error of the {len(campaigns)} campaigns (one calibration each, all its runs): "
             "percentiles over the campaigns\n",
             "| figure | P10 | P25 | median (95 % interval) | P75 | P90 | campaigns within 30 % of the published |",
             "|---|---|---|---|---|---|---|"]
    for key in ("median", "iqr", "max"):
        p = [f"{v:.3f}" for v in _percentiles([c[key] for c in campaigns])]
        if interval and key in interval:
            p[2] += f" ({interval[key][0]:.3f}-{interval[key][1]:.3f})"
        count = "" if not within else f"{within[key]} of {within['campaigns']}"
        lines.append(f"| {key} (mm) | " + " | ".join(p) + f" | {count} |")
    if within:
        lines.append(f"\nAll three within 30 % at once: {within['all_three']} of {within['campaigns']} campaigns.")
    if check:
        lines.append(f"The campaigns move the true-frame runs by each calibration's error; against the "
                     f"{check['runs']} runs executed with their own calibration they differ by at most "
                     f"{check['median_difference_mm']:.4f} mm in a run's median, {check['max_difference_mm']:.4f} mm in its max.")
    return "\n".join(lines)

"""The calibration qualification as plain data: run the synthetic tests, summarise, tabulate.

Pure apart from the optional progress callback: a seed in, a JSON-able report out. The
`pbdcell qualify calibration` shell and the cell's qualification report both build on it.
"""
from __future__ import annotations

from dataclasses import asdict
from typing import Callable

import numpy as np

from pbdcell.calibration.corner_model import FREE, PERPENDICULAR
from pbdcell.calibration.montecarlo import (
    BOUND,
    BOUND_FREE,
    NOISE_READINGS,
    SyntheticTest,
    sensitivity_configs,
    simulate,
    summarize,
)

REPORT_SCHEMA = "pbdcell.qualify.calibration"
REPORT_VERSION = 1
METHODS = ("paper", "optimal")
NON_SQUARE_ANGLE_DEG = 88.0

# Antonelli & Astanin 2016, the synthetic test (method.md)
PUBLISHED = {"origin_mm": {"median": 0.10, "p9545": 0.18}, "x_axis_deg": {"median": 0.020, "p9545": 0.034}}

Progress = Callable[[int, int, str], None]  # (done, total, what is running)


def _stage_sizes(trials: int, sensitivity_trials: int) -> list[int]:
    return [trials] * len(NOISE_READINGS) + [sensitivity_trials] * (1 + len(sensitivity_configs(SyntheticTest())))


def total_trials(trials: int, sensitivity_trials: int | None = None) -> int:
    """How many trials `run_calibration_qualification` runs (its progress total)."""
    sensitivity_trials = min(trials, 300) if sensitivity_trials is None else sensitivity_trials
    return sum(_stage_sizes(trials, sensitivity_trials))


def run_calibration_qualification(
    trials: int = 1000,
    *,
    seed: int = 1,
    sensitivity_trials: int | None = None,
    progress: Progress | None = None,
) -> tuple[dict, dict]:
    """(report, raw errors per trial of the two noise readings) of the whole qualification."""
    sensitivity_trials = min(trials, 300) if sensitivity_trials is None else sensitivity_trials
    total = sum(_stage_sizes(trials, sensitivity_trials))
    done = 0
    rng = np.random.default_rng(seed)

    def run(config, n, label, bound_models=(PERPENDICULAR, FREE)):
        nonlocal done
        start = done

        def on_trial(i):
            if progress:
                progress(start + i, total, label)

        errors = simulate(config, n, rng.spawn(1)[0], methods=METHODS, bound_models=bound_models, on_trial=on_trial)
        done = start + n
        return errors

    base = SyntheticTest()
    raw, readings = {}, {}
    for reading in NOISE_READINGS:
        config = base.with_(noise_reading=reading)
        raw[reading] = run(config, trials, f"published test, sigma 1 mm {reading}")
        readings[reading] = {"test": asdict(config), "summary": summarize(raw[reading])}
    non_square = base.with_(edge_angle_deg=NON_SQUARE_ANGLE_DEG)
    # the square-corner bound does not describe a non-square corner: only the free model's
    non_square_summary = summarize(run(non_square, sensitivity_trials, f"edges at {NON_SQUARE_ANGLE_DEG:g} deg",
                                       bound_models=(FREE,)))
    sensitivity = []
    for parameter, value, config in sensitivity_configs(base):
        summary = summarize(run(config, sensitivity_trials, f"sensitivity {parameter} = {value:g}"))
        sensitivity.append({"parameter": parameter, "value": value, "summary": summary})
    report = {
        "schema": REPORT_SCHEMA,
        "version": REPORT_VERSION,
        "seed": seed,
        "trials": trials,
        "sensitivity_trials": sensitivity_trials,
        "published": PUBLISHED,
        "readings": readings,
        "non_square": {"test": asdict(non_square), "summary": non_square_summary},
        "sensitivity": sensitivity,
    }
    return report, raw


def _cell(summary: dict, name: str, metric: str, digits: int) -> str:
    values = summary[name][metric]
    return f"{values['median']:.{digits}f} / {values['p9545']:.{digits}f}"


ROWS = (("paper", "published method"), ("optimal", "ours (optimal)"), (BOUND, "Cramer-Rao bound"),
        (BOUND_FREE, "bound, free edge angle"))


def format_table(report: dict) -> str:
    """The comparison table: median / 95.45th percentile of origin and X-axis error."""
    lines = [
        f"Synthetic cuboid-edge test: 2 x {SyntheticTest().edge_length_mm:g} mm edges, "
        f"{SyntheticTest().points_per_edge} points each (dense at both ends), "
        f"{report['trials']} trials, seed {report['seed']}",
        "",
        f"{'noise':<16} {'estimator':<24} {'origin mm (med / P95.45)':>26} {'X axis deg (med / P95.45)':>28}",
    ]
    for reading, block in report["readings"].items():
        label = {"rms3d": "1 mm 3-D RMS", "per_axis": "1 mm per axis"}[reading]
        for name, title in ROWS:
            lines.append(f"{label:<16} {title:<24} {_cell(block['summary'], name, 'origin_mm', 3):>26} "
                         f"{_cell(block['summary'], name, 'x_axis_deg', 4):>28}")
    published = report["published"]
    lines.append(f"{'sigma = 1 mm':<16} {'published figures':<24} "
                 f"{published['origin_mm']['median']:.2f} / {published['origin_mm']['p9545']:.2f}".ljust(68)
                 + f"{published['x_axis_deg']['median']:.3f} / {published['x_axis_deg']['p9545']:.3f}".rjust(28))
    ns = report["non_square"]
    lines += ["", f"Edges at {ns['test']['edge_angle_deg']:g} deg (1 mm 3-D RMS, {report['sensitivity_trials']} trials):"]
    for name, title in ROWS:
        if name not in ns["summary"]:
            continue
        lines.append(f"{'':<16} {title:<24} {_cell(ns['summary'], name, 'origin_mm', 3):>26} "
                     f"{_cell(ns['summary'], name, 'x_axis_deg', 4):>28}")
    lines += ["", f"Sensitivity (1 mm 3-D RMS, {report['sensitivity_trials']} trials; origin mm, X axis deg, median / P95.45):",
              f"{'parameter':<18} {'value':>7} {'paper origin':>16} {'ours origin':>16} {'bound origin':>16} "
              f"{'paper X':>18} {'ours X':>18}"]
    for row in report["sensitivity"]:
        s = row["summary"]
        lines.append(f"{row['parameter']:<18} {row['value']:>7g} {_cell(s, 'paper', 'origin_mm', 3):>16} "
                     f"{_cell(s, 'optimal', 'origin_mm', 3):>16} {_cell(s, BOUND, 'origin_mm', 3):>16} "
                     f"{_cell(s, 'paper', 'x_axis_deg', 4):>18} {_cell(s, 'optimal', 'x_axis_deg', 4):>18}")
    return "\n".join(lines)

"""Histograms with kernel density estimates of the calibration errors (as the paper's figures show them)."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import gaussian_kde

from pbdcell.calibration.montecarlo import BOUND

SERIES = (("paper", "published method", "tab:orange"), ("optimal", "ours (optimal)", "tab:blue"),
          (BOUND, "Cramer-Rao bound", "tab:gray"))
PANELS = (("origin_mm", "origin displacement |do| (mm)"), ("x_axis_deg", "X-axis angular error (deg)"))


def error_histograms(errors: dict[str, dict[str, np.ndarray]], title: str) -> Figure:
    """One panel per metric; each estimator as a histogram, its KDE, and its median and 95.45th percentile."""
    figure = Figure(figsize=(11, 4.2), layout="constrained")
    figure.suptitle(title)
    for axes, (metric, label) in zip(figure.subplots(1, len(PANELS)), PANELS):
        top = max(np.percentile(errors[name][metric], 99.5) for name, _, _ in SERIES)
        grid = np.linspace(0.0, top, 300)
        bins = np.linspace(0.0, top, 40)
        for name, legend, colour in SERIES:
            values = errors[name][metric]
            axes.hist(values, bins=bins, density=True, alpha=0.25, color=colour)
            kde = gaussian_kde(values)
            # errors are >= 0: reflect the kernel at zero so no density leaks below it
            axes.plot(grid, kde(grid) + kde(-grid), color=colour, label=legend)
            axes.axvline(np.median(values), color=colour, linestyle="--", linewidth=0.8)
            axes.axvline(np.percentile(values, 95.45), color=colour, linestyle=":", linewidth=0.8)
        axes.set_xlabel(label)
        axes.set_ylabel("density")
        axes.set_xlim(0.0, top)
        axes.legend(title="dashed: median, dotted: P95.45", fontsize="small", title_fontsize="small")
    return figure

"""Writing a report: report.json, one PNG per plot, and report.html embedding them (shell)."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .report_html import render_report


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def png_bytes(figure: Figure, dpi: int = 100) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def write_report(out: Path, report: dict, plots: dict[str, Figure], notes: dict[str, str] | None = None) -> dict:
    """Write everything into `out`; returns {kind: path} of the files written."""
    out.mkdir(parents=True, exist_ok=True)
    images, files = {}, {}
    for name, figure in plots.items():
        images[name] = png_bytes(figure)
        filename = name.replace(":", "_") + ".png"
        (out / filename).write_bytes(images[name])
        files[name] = filename
    report = {**report, "plots": files}
    (out / "report.json").write_text(json.dumps(_jsonable(report), indent=1) + "\n")
    (out / "report.html").write_text(render_report(report, images, notes))
    return {"json": out / "report.json", "html": out / "report.html", **{k: out / v for k, v in files.items()}}

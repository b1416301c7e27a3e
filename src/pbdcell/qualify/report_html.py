"""The qualification report as one self-contained HTML page (pure: dicts and PNG bytes in, text out)."""
from __future__ import annotations

import base64
import html

from .real_cell_tables import format_real_cell

STAGE_TITLES = {
    "tip": "1. Tip repeatability (pointer on a fixed support)",
    "calibration": "2. Calibration repeatability over repeated acquisitions",
    "synthetic_calibration": "3. Synthetic calibration test (the published Monte Carlo)",
    "demonstration": "4. Demonstration precision and path approximation",
    "execution": "5. Form error of executed programs (ISO 9283 path accuracy and repeatability)",
}

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1150px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1.05em; margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.unknown { color: #a33; font-style: italic; } .note { color: #555; font-size: 0.9em; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
"""


def _text(value) -> str:
    return html.escape(str(value))


def _number(value, digits: int = 4) -> str:
    if value is None:
        return '<span class="unknown">unknown</span>'
    if isinstance(value, str):
        return _text(value)
    if float(value) != 0 and abs(float(value)) < 10 ** -digits:
        return f"{float(value):.2e}"
    return f"{float(value):.{digits}f}".rstrip("0").rstrip(".") if abs(float(value)) >= 1 else f"{float(value):.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{_text(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _cell(content: str, numeric: bool = False) -> str:
    return f'<td class="num">{content}</td>' if numeric else f"<td>{content}</td>"


def _figures_table(figures: dict) -> str:
    rows = [[_cell(_text(name)), _cell(_number(f["value"]), True), _cell(_text(f["unit"])),
             _cell(_text(f["samples"]), True), _cell(_text(f["iso"]))]
            for name, f in figures.items() if isinstance(f, dict) and "value" in f]
    return _table(["figure", "value", "unit", "samples", "meaning (ISO 5725 / ISO 9283)"], rows)


def _figure_tables(section: dict, title: str = "") -> str:
    """Every `figures` dict found in a section, each under the path that leads to it."""
    parts = []
    if "figures" in section:
        figures = section["figures"]
        flat = {}
        for name, value in figures.items():
            if isinstance(value, dict) and "value" not in value:  # nested distributions
                flat.update({f"{name} {k}": v for k, v in value.items() if isinstance(v, dict) and "value" in v})
            else:
                flat[name] = value
        parts.append((f"<h3>{_text(title)}</h3>" if title else "") + _figures_table(flat))
    for key, value in section.items():
        if key in ("figures", "raw", "profile") or not isinstance(value, dict):
            continue
        value = {k: v for k, v in value.items() if k != "profile"}  # per-plane arrays: plotted, not tabled
        if value and all(isinstance(v, dict) and "value" in v for v in value.values()):
            parts.append(f"<h3>{_text((title + ' ' + key).strip())}</h3>" + _figures_table(value))
        elif any(isinstance(v, dict) for v in value.values()):
            parts.append(_figure_tables(value, (title + " " + key).strip()))
    return "".join(parts)


def _image(png: bytes, alt: str) -> str:
    return f'<img alt="{_text(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _budget_table(rows: list[dict]) -> str:
    out = []
    for row in rows:
        measured = _number(row["measured_mm"])
        if row.get("measured_max_mm") is not None:
            measured += " / " + _number(row["measured_max_mm"])
        published = row["published_mm"]
        published = _number(published) if published is None or isinstance(published, str) else f"{published:g}"
        out.append([_cell(_text(row["stage"])), _cell(published, True), _cell(measured, True),
                    _cell("" if row["samples"] is None else _text(row["samples"]), True),
                    _cell(_text(row["status"])), _cell(_text(row["how"]))])
    return _table(["stage", "published (mm)", "this cell (mm)", "samples", "status", "how"], out)


def _side_by_side_table(rows: list[dict]) -> str:
    return _table(["experiment", "published", "pbdcell", "samples"],
                  [[_cell(_text(r["experiment"])), _cell(_number(r["published"]) if r["published"] else "-", True),
                    _cell(_number(r["pbdcell"]), True), _cell("" if r["samples"] is None else _text(r["samples"]), True)]
                   for r in rows])


def _numeric(text: str) -> bool:
    return bool(text) and text.lstrip("+-")[:1].isdigit()


def _markdown(text: str) -> str:
    """The real-cell tables (`real_cell_tables`: pipe tables with a header and its rule, and plain
    lines) as HTML. Our own fixed output of two constructs: not worth a Markdown library in every image."""
    out, rows = [], []

    def tables_out() -> None:
        if rows:
            body = [r for r in rows[1:] if not all(set(c) <= set("-: ") for c in r)]
            out.append(_table(rows[0], [[_cell(_text(c), _numeric(c)) for c in r] for r in body]))
            rows.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
            continue
        tables_out()
        if line.strip():
            out.append(f"<p class='note'>{_text(line.strip())}</p>")
    tables_out()
    return "\n".join(out)


def summary_tables(report: dict) -> str:
    """The report's summary as HTML: the published experiments side by side, the error budget and,
    for a simulated real cell, its validation (what the UI's Qualify page shows, and the page's top)."""
    parts = []
    if report.get("side_by_side"):
        parts += ["<h2>Published experiments side by side</h2>", _side_by_side_table(report["side_by_side"])]
    parts += ["<h2>Error budget, camera to weld</h2>",
              "<p class='note'>Repeatability of each stage; rows the cell cannot measure are marked unknown.</p>",
              _budget_table(report["budget"])]
    if (report.get("stages") or {}).get("real_cell"):
        parts += ["<h2>The simulated real cell against the published real figures</h2>",
                  _markdown(format_real_cell(report["stages"]["real_cell"]))]
    return "\n".join(parts)


def render_report(report: dict, images: dict[str, bytes], notes: dict[str, str] | None = None) -> str:
    """The HTML page: summary tables first, then one section per stage with its figures and plots.

    `images` maps a stage name (or "stage:suffix") to PNG bytes, embedded as data URIs."""
    notes = notes or {}
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{_text(report['title'])}</title>"
             f"<style>{STYLE}</style></head><body>",
             f"<h1>{_text(report['title'])}</h1>",
             f"<p class='note'>{_text(report['summary'])}</p>"]
    parts.append(summary_tables(report))
    for stage, title in STAGE_TITLES.items():
        section = report["stages"].get(stage)
        if section is None:
            continue
        parts.append(f"<h2>{_text(title)}</h2>")
        if stage in notes:
            parts.append(f"<p class='note'>{_text(notes[stage])}</p>")
        for name, png in images.items():
            if name == stage or name.startswith(stage + ":"):
                parts.append(_image(png, name))
        if stage == "synthetic_calibration":
            parts.append(f"<pre>{_text(section.get('table', ''))}</pre>")
        else:
            parts.append(_figure_tables(section))
    if report.get("missing"):
        parts.append("<h2>Not in this report</h2><ul>" + "".join(f"<li>{_text(m)}</li>" for m in report["missing"])
                     + "</ul>")
    parts.append(f"<p class='note'>{_text(report.get('footer', ''))}</p></body></html>")
    return "\n".join(parts)

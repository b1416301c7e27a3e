"""The Qualify page's data: `pbdcell qualify ...` output directories found under `qualify_dir`.

A report is a `<subject>.json` written by a harness with a map naming its plots (`files`
for `pbdcell qualify calibration`, `plots` for the full report of `pbdcell qualify
--simulated` / `report`, which also has its `report.html`); only files that a report names
are served, so the directory is never browsable.
"""
from __future__ import annotations

import json
from pathlib import Path

from pbdcell.errors import PbdError

SUBJECTS = ("calibration", "report")  # what `pbdcell qualify` writes: <subject>.json


class QualifyFilesError(PbdError):
    """A qualification file that is not there or cannot be read."""


def find_reports(root: str | None, unreadable: list[dict] | None = None) -> list[dict]:
    """[{subject, dir, report, path}] for every report under root (the root itself and one level
    down; `dir` relative to root, `path` the directory itself).
    A report that cannot be read hides nothing else: it goes to `unreadable` ({subject, dir,
    error}) when given, and is left out."""
    if not root or not Path(root).is_dir():
        return []
    base = Path(root)
    found = []
    for directory in [base, *sorted(p for p in base.iterdir() if p.is_dir())]:
        for subject in SUBJECTS:
            path = directory / f"{subject}.json"
            if not path.is_file():
                continue
            name = str(directory.relative_to(base))
            try:
                report = json.loads(path.read_text())
                if not isinstance(report, dict):
                    raise ValueError(f"expected a JSON object, got {type(report).__name__}")
            except (OSError, ValueError, RecursionError) as error:
                if unreadable is not None:
                    unreadable.append({"subject": subject, "dir": name,
                                       "error": f"{path.name}: {getattr(error, 'strerror', None) or error}"})
                continue
            found.append({"subject": subject, "dir": name, "report": report, "path": directory})
    return found


def has_html(entry: dict) -> bool:
    return entry["subject"] == "report" and (entry["path"] / "report.html").is_file()


def plot_names(entry: dict) -> list[str]:
    report = entry["report"]
    named = (report.get("plots") if entry["subject"] == "report" else report.get("files")) or {}
    return [str(n) for n in named.values() if str(n).endswith(".png")]


def cell_profile(entry: dict) -> str | None:
    """The simulated cell's error profile a report was computed on (`--cell`), None for a
    recorded cell or a report from before profiles existed."""
    report = entry["report"]
    if entry["subject"] != "report" or not report.get("simulated"):
        return None
    campaign = (report.get("inputs") or {}).get("campaign") or {}
    return str(campaign.get("cell", "ideal"))


def report_table(entry: dict) -> str | None:
    """The harness's own text table of a report, if the harness can format it."""
    if entry["subject"] == "report":
        from pbdcell.qualify.budget import format_budget, format_side_by_side
        from pbdcell.qualify.real_cell_tables import format_real_cell
        try:
            parts = [format_side_by_side(entry["report"]["side_by_side"])] if entry["report"].get("side_by_side") else []
            real_cell = (entry["report"].get("stages") or {}).get("real_cell")
            parts += [format_real_cell(real_cell)] if real_cell else []
            return "\n\n".join(parts + [format_budget(entry["report"]["budget"])])
        except (KeyError, TypeError, ValueError):
            return None
    if entry["subject"] == "calibration":
        from pbdcell.qualify.calibration_report import format_table
        try:
            return format_table(entry["report"])
        except (KeyError, TypeError, ValueError):
            return None
    return None


def report_tables_html(entry: dict) -> str | None:
    """A full report's summary tables as the report page renders them (HTML, every value escaped)."""
    if entry["subject"] != "report":
        return None
    from pbdcell.qualify.report_html import summary_tables
    try:
        return summary_tables(entry["report"])
    except (KeyError, TypeError, ValueError, AttributeError):
        return None


def plot_path(root: str | None, directory: str, name: str) -> Path:
    """The path of a plot that some report in `directory` names; anything else is refused."""
    for entry in find_reports(root):
        if entry["dir"] == directory and name in plot_names(entry):
            return Path(root) / directory / name
    raise QualifyFilesError(f"no report in {directory!r} names a plot {name!r}")


def html_path(root: str | None, directory: str) -> Path:
    """The self-contained report.html beside a full report in `directory`."""
    for entry in find_reports(root):
        if entry["dir"] == directory and has_html(entry):
            return entry["path"] / "report.html"
    raise QualifyFilesError(f"no full qualification report in {directory!r}")

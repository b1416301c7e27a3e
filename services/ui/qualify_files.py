"""The Qualify page's data: `pbdcell qualify ...` output directories found under `qualify_dir`.

A report is a `<subject>.json` written by a harness with a `files` map naming its plots;
only files that a report names are served, so the directory is never browsable.
"""
from __future__ import annotations

import json
from pathlib import Path

from pbdcell.errors import PbdError

SUBJECTS = ("calibration",)  # harnesses of `pbdcell qualify` that write <subject>.json


class QualifyFilesError(PbdError):
    """A qualification file that is not there or cannot be read."""


def find_reports(root: str | None) -> list[dict]:
    """[{subject, dir, report}] for every report under root (the root itself and one level down)."""
    if not root or not Path(root).is_dir():
        return []
    base = Path(root)
    found = []
    for directory in [base, *sorted(p for p in base.iterdir() if p.is_dir())]:
        for subject in SUBJECTS:
            path = directory / f"{subject}.json"
            if path.is_file():
                try:
                    report = json.loads(path.read_text())
                except (OSError, ValueError) as error:
                    raise QualifyFilesError(f"{path}: {error}") from None
                found.append({"subject": subject, "dir": str(directory.relative_to(base)), "report": report})
    return found


def report_table(entry: dict) -> str | None:
    """The harness's own text table of a report, if the harness can format it."""
    if entry["subject"] == "calibration":
        from pbdcell.qualify.calibration_report import format_table
        try:
            return format_table(entry["report"])
        except (KeyError, TypeError, ValueError):
            return None
    return None


def plot_path(root: str | None, directory: str, name: str) -> Path:
    """The path of a plot that some report in `directory` names; anything else is refused."""
    for entry in find_reports(root):
        if entry["dir"] == directory and name in (entry["report"].get("files") or {}).values() \
                and name.endswith(".png"):
            return Path(root) / directory / name
    raise QualifyFilesError(f"no report in {directory!r} names a plot {name!r}")

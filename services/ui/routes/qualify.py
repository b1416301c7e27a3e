"""Qualification reports found in the configured directory: tables, plots, the full HTML."""
from __future__ import annotations

import asyncio

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse

from .. import qualify_files
from .common import plain_json

router = APIRouter(tags=["qualify"])


@router.get("/api/qualify", summary="Qualification reports found in the configured directory")
async def qualify(request: Request) -> dict:
    directory = request.app.state.settings.qualify_dir
    unreadable: list[dict] = []
    found = await asyncio.to_thread(qualify_files.find_reports, directory, unreadable)
    reports = [{"subject": e["subject"], "dir": e["dir"], "table": qualify_files.report_table(e),
                "tables_html": qualify_files.report_tables_html(e),
                "cell_profile": qualify_files.cell_profile(e),
                "plots": qualify_files.plot_names(e), "html": qualify_files.has_html(e),
                "summary": {k: v for k, v in e["report"].items()
                            if k not in ("trial_errors", "files", "plots", "stages")}}
               for e in found]
    return plain_json({"qualify_dir": directory, "reports": reports, "unreadable": unreadable})


@router.get("/api/qualify/plot", summary="A plot named by a report", response_class=FileResponse)
async def qualify_plot(request: Request, dir: str, name: str) -> FileResponse:
    try:
        path = await asyncio.to_thread(qualify_files.plot_path, request.app.state.settings.qualify_dir, dir, name)
    except qualify_files.QualifyFilesError as exc:
        raise HTTPException(404, str(exc)) from None
    return FileResponse(path, media_type="image/png")


@router.get("/api/qualify/html", summary="The self-contained HTML of a full qualification report",
            response_class=FileResponse)
async def qualify_html(request: Request, dir: str) -> FileResponse:
    try:
        path = await asyncio.to_thread(qualify_files.html_path, request.app.state.settings.qualify_dir, dir)
    except qualify_files.QualifyFilesError as exc:
        raise HTTPException(404, str(exc)) from None
    return FileResponse(path, media_type="text/html")

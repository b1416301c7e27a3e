"""The Teach page shows that the planner cannot store samples (and that samples were lost)."""
from __future__ import annotations

import time

import pytest
import zenoh

from pbdcell.bus.config import BusConfig
from pbdcell.bus.contract import RECORDING, TOPICS
from tests.ui.test_browser import CHROMIUM, playwright_api  # noqa: F401 (skips without them)
from tests.ui.uicell import start_ui


def recording(**values) -> bytes:
    base = dict(recording=True, demonstration_id="demo-x", samples_stored=240, duration_s=2.0, calibration_id=None,
                seam_open=False)
    return RECORDING.encode(RECORDING.build(**{**base, **values}))


def test_the_teach_page_says_when_samples_are_not_stored(ui_cell):
    base = start_ui(ui_cell.processes, ui_cell.directory)
    key = TOPICS["recording"].key_for("test")
    with zenoh.open(BusConfig(cell_id="test", connect=(ui_cell.endpoint,)).zenoh_config_object()) as session, \
            playwright_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page()
        page.goto(base + "/")
        page.click("#tabs button[data-page=teach]")
        text = "document.querySelector('#recording').textContent"

        def show(payload: bytes, expected: str, unless: str | None = None) -> None:
            # `unless`: what the previous message showed beside `expected` (its text may hold both)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:  # the UI's subscription may still be on its way
                session.put(key, payload)
                shown = page.evaluate(text) or ""
                if expected in shown and (unless is None or unless not in shown):
                    return
                time.sleep(0.2)
            pytest.fail(f"{expected!r} never shown: {page.evaluate(text)!r}")

        show(recording(storage_error="planner.sqlite: database or disk is full", samples_pending=480),
             "NOT STORING: planner.sqlite: database or disk is full; 480 samples waiting")
        assert page.get_attribute("#recording", "class") == "warning"
        show(recording(storage_error=None, samples_pending=0, samples_lost=130), "130 samples LOST")
        show(recording(storage_error=None, samples_pending=0, samples_lost=0), "240 samples stored", unless="LOST")
        assert page.get_attribute("#recording", "class") == "muted"
        browser.close()

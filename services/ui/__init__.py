"""pbdcell_ui: the web UI service (`pbdcell ui`); see docs/ui.md."""

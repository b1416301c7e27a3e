"""Qualification harnesses: reproducible measurements of each stage of the cell."""

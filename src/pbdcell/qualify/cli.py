"""`pbdcell qualify SUBJECT ...`: one harness per stage; each module has its own `main(argv)`.

`pbdcell qualify --simulated ...` is the same as `pbdcell qualify simulated ...`.
"""
from __future__ import annotations

import importlib
import sys

# subject -> (module with main(argv), one-line help); add a stage by adding a line
HARNESSES: dict[str, tuple[str, str]] = {
    "calibration": ("pbdcell.qualify.calibration", "synthetic cuboid-edge test: published method, ours, the bound"),
    "simulated": ("pbdcell.qualify.simulated", "the full qualification report on the simulated cell (--simulated)"),
    "report": ("pbdcell.qualify.recorded", "the qualification report from the cell's recordings"),
}


def usage() -> str:
    width = max(map(len, HARNESSES))
    lines = ["usage: pbdcell qualify SUBJECT [ARGS...]   (or: pbdcell qualify --simulated [--out DIR] [--quick])",
             "", "subjects:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in HARNESSES.items()]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if "--simulated" in argv:
        argv = ["simulated", *[a for a in argv if a != "--simulated"]]
    subject, rest = argv[0], argv[1:]
    if subject not in HARNESSES:
        print(f"pbdcell qualify: unknown subject {subject!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(HARNESSES[subject][0])
    return int(module.main(rest) or 0)

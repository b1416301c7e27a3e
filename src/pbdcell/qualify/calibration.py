"""`pbdcell qualify calibration`: the published synthetic test, our method and the bound.

Shell around `calibration_report`: progress bar on stderr, JSON and PNG files, the table on stdout.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from pbdcell.calibration.montecarlo import NOISE_READINGS

from .calibration_plots import error_histograms
from .calibration_report import format_table, run_calibration_qualification


class ProgressBar:
    """A one-line text bar, redrawn at most a few times a second."""

    def __init__(self, stream, width: int = 30):
        self.stream, self.width = stream, width
        self.started = time.monotonic()
        self.last_draw = 0.0

    def __call__(self, done: int, total: int, label: str) -> None:
        now = time.monotonic()
        if done < total and now - self.last_draw < 0.2:
            return
        self.last_draw = now
        filled = int(self.width * done / total)
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r[{bar}] {done}/{total} {now - self.started:5.0f} s  {label[:50]:<50}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pbdcell qualify calibration", description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000, help="trials per noise reading (default 1000)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the whole run (default 1)")
    parser.add_argument("--sensitivity-trials", type=int, help="trials per sensitivity row (default min(trials, 300))")
    parser.add_argument("--out", type=Path, default=Path("qualify-calibration"),
                        help="directory for calibration.json and the PNG histograms (default ./qualify-calibration)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.trials < 2 or (args.sensitivity_trials is not None and args.sensitivity_trials < 2):
        print("pbdcell qualify calibration: error: need at least 2 trials", file=sys.stderr)
        return 1
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"pbdcell qualify calibration: error: cannot create {args.out}: {error.strerror}", file=sys.stderr)
        return 1
    progress = None if args.no_progress else ProgressBar(sys.stderr)
    report, raw = run_calibration_qualification(args.trials, seed=args.seed,
                                                sensitivity_trials=args.sensitivity_trials, progress=progress)
    report["files"] = {"json": "calibration.json"}
    for reading in NOISE_READINGS:
        name = f"calibration_{reading}.png"
        title = f"Synthetic test, sigma = 1 mm ({reading}), {args.trials} trials"
        error_histograms(raw[reading], title).savefig(args.out / name, dpi=110)
        report["files"][reading] = name
    report["trial_errors"] = {
        reading: {name: {metric: values.tolist() for metric, values in metrics.items()} for name, metrics in errors.items()}
        for reading, errors in raw.items()
    }
    (args.out / "calibration.json").write_text(json.dumps(report, indent=1) + "\n")
    print(format_table(report))
    print(f"\nwrote {args.out / 'calibration.json'} and " + ", ".join(str(args.out / report["files"][r]) for r in NOISE_READINGS))
    return 0

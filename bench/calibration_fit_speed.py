"""Time per user-frame fit, optimal against the published method, on the synthetic test.

Prints measured times and their ratio; asserts nothing (DEVELOPING.md).
Run: .venv/bin/python bench/calibration_fit_speed.py [trials]
"""
import sys
import time

import numpy as np

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial


def main(trials: int = 300) -> None:
    rng = np.random.default_rng(1)
    traces = [synthetic_trial(SyntheticTest(rest_points=30), rng) for _ in range(trials)]
    timings = {}
    for method in ("paper", "optimal"):
        start = time.perf_counter()
        for trial in traces:
            fit_user_frame(trial.x_line, trial.y_line, method=method)
        timings[method] = (time.perf_counter() - start) / trials
    for method, seconds in timings.items():
        print(f"{method:>8}: {seconds * 1e3:.2f} ms per fit (2 x 160 points)")
    print(f"optimal / paper time ratio: {timings['optimal'] / timings['paper']:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)

"""The published procedure and pbdcell's methods on several simulated paper cells.

The report runs one simulated cell (cell seed 0); a real cell is one draw of its static errors too
(the bar's field, the TCP and taught-frame errors, the arm's accuracy). This runs the report's
experiments on cells 0..N-1, each with its own draws and the same operator, and prints per cell:
- the published method: origin s_r x / y / z and X-angle mean over `calibrations` acquisitions, and
  the form error median over those calibrations as campaigns that each execute every demonstration
  (the report's reading: `stages.shared_calibration_section`) with how many campaigns lie within 30 % of 0.4 mm;
- pbdcell's frame (the last calibration method) and its executed S seams, each method added to the
  previous (`qualify.improved`), median / IQR / max;
then the factor of pbdcell's best over the published real figures, cell by cell. Asserts nothing.
Run: .venv/bin/python bench/realcell_cells.py [cells (6)] [demonstrations (12)] [calibrations (50)]
"""
import sys
from dataclasses import replace

from pbdcell.qualify import improved as methods
from pbdcell.qualify.campaign import Campaign, _calibration_stage, shared_calibration_campaigns, true_frame_runs
from pbdcell.qualify.stages import shared_calibration_section
from pbdcell.qualify.validation import campaigns_within

PUBLISHED = {"origin_sigma_x": 0.8, "origin_sigma_y": 0.3, "origin_sigma_z": 0.9, "x_angle_mean": 0.13,
             "transverse_at_lever_from_mean_angle": 2.3, "median": 0.4, "max": 2.6}


def one_cell(campaign: Campaign) -> dict:
    calibration, fitted = _calibration_stage(campaign, lambda _: None)
    reference, runs, world = true_frame_runs(campaign)
    shared = shared_calibration_section(reference, shared_calibration_campaigns(campaign, runs, fitted["paper"], world))
    within = campaigns_within(shared["campaigns"])
    frames, extra = methods.improved_calibrations(campaign, None)
    session = methods.robot_assisted(campaign)
    demos = methods.improved_demonstrations(campaign, extra["frames"], extra["fixture_reference_mm"], session,
                                            campaign.demonstrations)
    ours = frames[list(frames)[-1]]["figures"]
    best = demos[list(demos)[-1]]["figures"]
    return {"published": {k: calibration["paper"]["figures"][k]["value"] for k in list(PUBLISHED)[:5]},
            "form_median": shared["figures"]["median"]["value"],
            "within": within["median"], "campaigns": within["campaigns"],
            "pbdcell": {**{k: ours[k]["value"] for k in list(PUBLISHED)[:5]},
                        "median": best["median"]["value"], "max": best["max"]["value"]},
            "methods": {name: tuple(s["figures"][k]["value"] for k in ("median", "iqr", "max"))
                        for name, s in demos.items()}}


def main(cells: int = 6, demonstrations: int = 12, calibrations: int = 50) -> None:
    print(f"{cells} cells, {calibrations} calibrations and {demonstrations} demonstrations each; published real "
          f"figures {PUBLISHED}")
    factors = []
    for cell_seed in range(cells):
        r = one_cell(replace(Campaign(), cell_seed=cell_seed, demonstrations=demonstrations,
                             calibrations=calibrations))
        p, o = r["published"], r["pbdcell"]
        print(f"\ncell {cell_seed}: published method s_r {p['origin_sigma_x']:.3f} / {p['origin_sigma_y']:.3f} / "
              f"{p['origin_sigma_z']:.3f} mm, X angle {p['x_angle_mean']:.3f} deg; form error median over "
              f"{r['campaigns']} campaigns {r['form_median']:.3f} mm ({r['form_median'] / PUBLISHED['median']:.2f}x "
              f"the published; {r['within']} campaigns within 30 %)")
        print(f"  pbdcell frame s_r {o['origin_sigma_x']:.3f} / {o['origin_sigma_y']:.3f} / {o['origin_sigma_z']:.3f} mm, "
              f"X angle {o['x_angle_mean']:.3f} deg, transverse at 1 m {o['transverse_at_lever_from_mean_angle']:.2f} mm")
        for name, (median, iqr, biggest) in r["methods"].items():
            print(f"  {name:44s} {median:.3f} / {iqr:.3f} / {biggest:.3f} mm", flush=True)
        factors.append({k: PUBLISHED[k] / o[k] for k in PUBLISHED})
    print("\nfactor of pbdcell's best over the published real figures (>= 3 wanted), per cell:")
    for k in PUBLISHED:
        values = [f[k] for f in factors]
        print(f"  {k:38s} " + "  ".join(f"{v:5.1f}" for v in values) + f"   lowest {min(values):.1f}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:4]))

"""The ball lifting out of the joint: found above the seat, left out of the seam's path."""
import numpy as np
import pytest

from pbdcell.planning import PlannerSettings, plan_demonstration, validate_plan
from pbdcell.planning.fitting import sample_primitives
from pbdcell.planning.lift_off import bridge, implausible, lifted_samples
from pbdcell.planning.plan_geometry import programmed_seams
from pbdcell.planning.synthetic import DemoScript, render
from pbdcell.seams import Line, SeamPath, s_seam, straight_seam

DT_S = 1 / 120


def bump(n: int, start: int, length: int, peak_mm: float) -> np.ndarray:
    """A lift-off: the ball rises smoothly to `peak_mm` and comes down again."""
    z = np.zeros(n)
    z[start:start + length] = peak_mm * np.sin(np.linspace(0, np.pi, length))
    return z


def test_a_lift_off_is_found_above_the_seat_and_the_seated_noise_is_not():
    rng = np.random.default_rng(1)
    z = rng.normal(0.0, 0.07, 2400) + bump(2400, 1000, 40, 1.2)
    lifted, kept = lifted_samples(z, np.ones(2400, bool), DT_S, 0.3, noise_sigma_z_mm=0.07)
    above = np.flatnonzero(z - np.median(z) > 0.4)
    assert not kept
    assert np.isin(above[(above >= 1000) & (above < 1040)], np.flatnonzero(lifted)).all()
    # its shoulders go too (the running mean spreads them by half its 0.1 s), nothing else
    assert not lifted[:990].any() and not lifted[1050:].any()


def test_a_slanted_seam_keeps_every_sample():
    """The seat follows the work: a seam climbing 20 mm over 20 s is not out of its joint."""
    z = np.linspace(0, 20, 2400) + np.random.default_rng(2).normal(0.0, 0.07, 2400)
    lifted, _ = lifted_samples(z, np.ones(2400, bool), DT_S, 0.3, noise_sigma_z_mm=0.07)
    assert lifted.sum() == 0


def test_a_noisy_bar_raises_the_threshold_so_no_seated_sample_is_lost():
    z = np.random.default_rng(3).normal(0.0, 0.8, 12000)  # averaged over 0.1 s, 0.3 mm is 1.3 sigma
    assert lifted_samples(z, np.ones(len(z), bool), DT_S, 0.3)[0].mean() > 0.05
    lifted, _ = lifted_samples(z, np.ones(len(z), bool), DT_S, 0.3, noise_sigma_z_mm=0.8)
    assert lifted.mean() < 5e-3


def test_a_stretch_longer_than_the_path_can_bridge_is_kept_and_reported():
    z = bump(2400, 800, 180, 2.0)  # 1.5 s off the seat
    lifted, kept = lifted_samples(z, np.ones(2400, bool), DT_S, 0.3, max_run_s=1.0)
    assert not lifted.any() and len(kept) == 1 and 1.4 < kept[0] < 1.7
    assert lifted_samples(z, np.ones(2400, bool), DT_S, 0.3, max_run_s=2.0)[0].sum() > 160


def test_an_occlusion_inside_a_lift_off_is_part_of_its_stretch_and_one_alone_is_not():
    z = bump(1200, 200, 60, 1.5)
    measured = np.ones(1200, bool)
    measured[215:235] = False  # occluded while the ball was up: interpolated grid points
    measured[800:830] = False  # occluded while seated
    lifted, _ = lifted_samples(z, measured, DT_S, 0.3)
    assert lifted[215:235].all()  # the bridge has to span them too
    assert not lifted[790:840].any()


def test_a_bridge_follows_an_arc_and_keeps_the_path_s_direction_at_both_ends():
    angle = np.linspace(0, 1.2, 241)  # 72 deg of a 60 mm arc, on the grid
    arc = np.column_stack([60 * np.cos(angle), 60 * np.sin(angle), np.zeros_like(angle)])
    lifted = np.zeros(len(arc), bool)
    lifted[60:180] = True
    guessed = arc.copy()
    guessed[60:180] += [0.0, 0.0, 5.0]  # whatever the smoothing made of the stretch
    bridged, unbridged = bridge(guessed, lifted, 12)
    assert not unbridged.any()
    assert np.abs(np.linalg.norm(bridged[:, :2], axis=1) - 60).max() < 0.02
    assert np.abs(bridged[:, 2]).max() < 1e-9


def test_a_bridge_across_a_corner_is_implausible_and_one_along_the_seam_is_not():
    t = np.arange(481) * DT_S
    x = np.minimum(t, 2.0) * 30.0
    y = np.maximum(t - 2.0, 0.0) * 30.0  # a square corner at (60, 0), taken at 30 mm/s
    lifted = (t > 1.6) & (t < 2.4)
    h = np.where(lifted, 1.0, 0.0)
    raw = np.column_stack([x, y, h])  # up by 1 mm and not across: the seam's own corner under it
    bridged, _ = bridge(np.column_stack([x, y, np.zeros_like(t)]), lifted, 12)
    measured = np.ones(len(t), bool)
    assert implausible(raw, bridged, lifted, measured, 0.3)[lifted].all()
    straight = np.column_stack([t * 30.0, np.zeros_like(t), h])
    assert not implausible(straight, bridge(straight * [1, 1, 0], lifted, 12)[0], lifted, measured, 0.3).any()


def test_a_stretch_at_the_end_of_the_path_is_left_as_it_was():
    path = np.column_stack([np.arange(100.0), np.zeros(100), np.zeros(100)])
    lifted = np.zeros(100, bool)
    lifted[95:] = True
    bridged, unbridged = bridge(path + [0, 0, 1], lifted, 12)
    assert unbridged[95:].all() and np.array_equal(bridged, path + [0, 0, 1])


def with_lift_offs(demo, truth_user_normal, bursts):
    """The demonstration with the ball lifted out of a 45 deg V-channel at `bursts` (t_s, duration_s,
    peak_mm): up by h and across the seam by h (tan 45 deg), as the simulated operator does."""
    user = demo.measured_user_mm()
    for t0, duration, peak in bursts:
        k = (demo.t_s >= t0) & (demo.t_s < t0 + duration)
        h = peak * np.sin(np.pi * (demo.t_s[k] - t0) / duration)
        user[k] += h[:, None] * (np.array([0.0, 0.0, 1.0]) + truth_user_normal(demo.tip_user_mm[k]))
    tip = demo.origin_mocap_mm + user @ demo.R_mocap_from_user.T
    return tip


def form_error_mm(plan, truth) -> float:
    programmed = programmed_seams(plan)["seam-1"]
    return float(truth.distance_to(sample_primitives(list(programmed.elements), 0.05)).max())


def test_the_planner_leaves_lift_offs_out_of_a_straight_seam():
    truth = straight_seam((0, 0, 0), (200, 0, 0))
    demo = render(DemoScript(start=(0, 0, 100), seed=4).demonstrate(truth), seed=4)
    seam = demo.seams[0]
    span = seam.t_end_s - seam.t_start_s
    bursts = [(seam.t_start_s + f * span, d, p) for f, d, p in ((0.2, 0.3, 1.2), (0.5, 0.6, 2.0), (0.8, 0.2, 0.8))]
    tip = with_lift_offs(demo, lambda p: np.tile([0.0, 1.0, 0.0], (len(p), 1)), bursts)
    plans = {lift_off: plan_demonstration(demo.t_s, tip, demo.origin_mocap_mm, demo.R_mocap_from_user,
                                          PlannerSettings(lift_off_mm=lift_off)) for lift_off in (None, 0.3)}
    for plan in plans.values():
        validate_plan(plan)
        assert len(plan["seams"]) == 1
    assert form_error_mm(plans[None], truth) > 1.0    # the path followed the ball up the flank
    assert form_error_mm(plans[0.3], truth) < 0.35    # bridged from the seated samples
    assert plans[0.3]["settings"]["lift_off_mm"] == 0.3


@pytest.mark.parametrize("seed", range(3))
def test_the_planner_leaves_lift_offs_out_of_an_s_seam(seed):
    truth = s_seam(start=(40, -30, 0), direction_deg=25 * seed)
    demo = render(DemoScript(start=(0, 0, 120), seed=seed).demonstrate(truth), seed=seed)
    seam = demo.seams[0]
    rng = np.random.default_rng(seed)
    starts = np.sort(rng.uniform(seam.t_start_s + 1.0, seam.t_end_s - 1.5, 4))
    bursts = [(t0, rng.uniform(0.15, 0.6), rng.uniform(0.6, 2.0)) for t0 in starts]

    def normal(p):  # across the seam, in the plane: towards the nearest point of the seam, turned
        nearest = truth.sample(0.05)
        along = np.gradient(nearest, axis=0)
        k = np.argmin(np.linalg.norm(p[:, None, :] - nearest[None], axis=2), axis=1)
        tangent = along[k] / np.linalg.norm(along[k], axis=1, keepdims=True)
        return np.cross([0.0, 0.0, 1.0], tangent)

    tip = with_lift_offs(demo, normal, bursts)
    kept = plan_demonstration(demo.t_s, tip, demo.origin_mocap_mm, demo.R_mocap_from_user,
                              PlannerSettings(lift_off_mm=None))
    left_out = plan_demonstration(demo.t_s, tip, demo.origin_mocap_mm, demo.R_mocap_from_user)
    assert form_error_mm(left_out, truth) < 0.45
    assert form_error_mm(kept, truth) > 2 * form_error_mm(left_out, truth)


def test_a_demonstration_without_lift_offs_plans_the_same_either_way():
    truth = s_seam()
    demo = render(DemoScript(start=(0, 0, 120), seed=7).demonstrate(truth), seed=7)
    plans = [plan_demonstration(demo.t_s, demo.tip_mocap_mm, demo.origin_mocap_mm, demo.R_mocap_from_user,
                                PlannerSettings(lift_off_mm=lift_off)) for lift_off in (None, 0.3)]
    assert plans[0]["moves"] == plans[1]["moves"]


def test_a_lift_off_over_a_corner_keeps_its_samples_rather_than_cut_the_corner():
    truth = SeamPath([Line((0, 0, 0), (80, 0, 0)), Line((80, 0, 0), (80, 80, 0))])
    demo = render(DemoScript(start=(0, 0, 100), seed=5).demonstrate(truth), seed=5)
    corner_s = demo.t_s[np.argmin(np.linalg.norm(demo.tip_user_mm - [80, 0, 0], axis=1))]
    tip = with_lift_offs(demo, lambda p: np.zeros((len(p), 3)), [(corner_s - 0.5, 1.0, 1.0)])  # straight up
    plan = plan_demonstration(demo.t_s, tip, demo.origin_mocap_mm, demo.R_mocap_from_user)
    assert any("where the seam turns" in w for w in plan["warnings"]), plan["warnings"]
    programmed = sample_primitives(list(programmed_seams(plan)["seam-1"].elements), 0.05)
    assert truth.distance_to(programmed * [1, 1, 0]).max() < 0.5  # in the plane: the corner is kept
